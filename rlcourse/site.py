"""The course as a static website, built from executed solution notebooks (Sphinx + MyST-NB).

Usage::

    python -m rlcourse.bench --seeds 0            # full-budget executed copies in runs/bench/
    python -m rlcourse.site                       # the site in runs/site/ (open runs/site/index.html)
    python -m rlcourse.site --execute-missing     # run lessons with no executed copy, in quick mode
    python -m rlcourse.site --executed DIR --seed 1 --output DIR --lessons 00 03
    python -m http.server -d runs/site -b 127.0.0.1 8000   # or serve it on localhost

The start page is README.md (its results table refreshed from ``results/``); each lesson page is
the executed ``solutions/NN_name.ipynb`` with its text, plots and videos. The executed copies come
from the benchmark, ``runs/bench/NN_name_seed<S>.ipynb`` (seed 0 unless ``--seed``); a lesson with
none is either executed here in quick mode (``--execute-missing``: small budgets, so its numbers
are not the benchmark's, as its page says) or named on the command line and given a short page that
says how to make it. The committed notebooks are never touched. The inline Rerun viewer needs a
running kernel, so a lesson page says where its 3D recording was instead; widget progress bars keep
their text. Everything is local: the theme's files and MathJax (from jupyter-server-mathjax) are
copied into the site, links are relative, and nothing is downloaded while building or viewing, so
``index.html`` works opened from disk (file://) or served.

The site is built into a fresh folder beside ``--output`` and swapped into place, and it lists what it
wrote in ``--output``/.rlcourse-site: an ``--output`` that holds anything else (a folder of yours, or
files added to an earlier build) is refused, never deleted.
"""

from __future__ import annotations

import argparse
import copy
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from rlcourse.paths import REPO_ROOT

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
RERUN_NOTE = (
    '<div class="admonition note rlcourse-rerun-note"><p class="admonition-title">Rerun 3D recording</p>'
    "<p>Here the notebook shows the recording in an inline Rerun viewer, which needs a running "
    "Jupyter kernel, so it is not part of this page. Run the lesson in JupyterLab to see it, or "
    "open the <code>.rrd</code> file it saves with <code>rerun FILE.rrd --bind 127.0.0.1</code>.</p></div>"
)
MANIFEST = ".rlcourse-site"
"""the file in a built site that lists, one relative path a line, every file the build wrote"""
QUICK_NOTE = (
    "```{note}\nThis page was built from a *quick-mode* run (small budgets, every cell still runs), "
    "so its scores and plots are smaller than the lesson's full run; the README's results table "
    "has the benchmark's numbers.\n```\n"
)


class SiteError(RuntimeError):
    """The site cannot be built as asked: what was wrong, and what to do."""


def _files_in(folder: Path) -> set[str]:
    """Every file (and link) under ``folder``, as paths relative to it with ``/``; links are not followed."""
    found = set()
    for root, dirs, files in os.walk(folder):
        links = [d for d in dirs if os.path.islink(os.path.join(root, d))]
        for name in files + links:
            found.add(Path(root, name).relative_to(folder).as_posix())
    return found


def check_output(output: Path) -> None:
    """Refuse an ``output`` that holds anything an earlier site build did not write (the build replaces it).

    Missing, an empty folder, or an earlier build (every file in it listed in its :data:`MANIFEST`) is fine.

    Raises:
        SiteError: ``output`` is a file, or holds files the site did not write, naming some of them.
    """
    if not output.exists() and not output.is_symlink():
        return
    if output.is_symlink() or not output.is_dir():
        raise SiteError(f"--output {output} is {'a link' if output.is_symlink() else 'a file'}, not a folder: "
                        "choose another --output (a new folder, or an earlier site build, which is replaced).")
    present = _files_in(output)
    manifest = output / MANIFEST
    written = (set(manifest.read_text(errors="replace").splitlines()) | {MANIFEST}) if manifest.is_file() else set()
    foreign = sorted(present - written)
    if foreign and not written and {"index.html", "_static/rlcourse.css"} <= present:
        raise SiteError(f"--output {output} looks like a site built before the builder listed what it writes (it has "
                        f"no {MANIFEST}), so it is not replaced: delete it yourself if it holds nothing of yours "
                        f"(rm -r {output}), or choose another --output.")
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        what = ("is an earlier site build, but holds files the site did not write" if written
                else "holds files the site builder did not write")
        raise SiteError(f"--output {output} {what} ({shown}). The builder replaces only an earlier build of its own: "
                        "choose another --output, or move those files away.")


def _swap_in(html: Path, output: Path) -> None:
    """Put the built ``html`` at ``output``: copied into a fresh folder beside it, listed, then swapped into place."""
    output.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{output.name}.new-", dir=output.parent))
    old = output.parent / f".{output.name}.old-{os.getpid()}-{time.time_ns()}"
    try:
        shutil.copytree(html, staging, dirs_exist_ok=True)
        (staging / MANIFEST).write_text("".join(f"{name}\n" for name in sorted(_files_in(staging))))
        os.chmod(staging, 0o755)  # mkdtemp makes the folder private; a site is for reading
        check_output(output)  # again, just before the swap: nothing was added to it meanwhile
        if output.exists():
            os.rename(output, old)
        os.rename(staging, output)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    shutil.rmtree(old, ignore_errors=True)  # the earlier build: only files the site wrote (checked above)


def read_executed(path: Path, seed: int):
    """An executed notebook, or :class:`SiteError` saying how to make it again."""
    import nbformat

    try:
        return nbformat.read(path, as_version=4)
    except Exception as error:
        raise SiteError(f"{path} is not a readable executed notebook ({type(error).__name__}: {str(error)[:200]}). "
                        f"Run the lesson again (python -m rlcourse.bench {path.name[:2]} --seeds {seed}), or delete "
                        "the file (its page then says how to make it).") from None


def lesson_sources(lessons: list[str] | None = None) -> list[Path]:
    """solutions/NN_*.ipynb, all or the given lesson numbers."""
    from rlcourse.bench import lesson_notebooks

    return lesson_notebooks(lessons)


def executed_copy(source: Path, executed_dir: Path, seed: int) -> Path | None:
    """The benchmark's executed copy of ``source`` for ``seed`` in ``executed_dir``, if there is one."""
    for name in (f"{source.stem}_seed{seed}.ipynb", f"{source.stem}.ipynb"):
        path = executed_dir / name
        if path.is_file():
            return path
    return None


def execute_quick(source: Path, destination: Path, timeout_s: int = 1200, seed: int = 0) -> Path:
    """Execute a solution notebook in quick mode (``RLCOURSE_QUICK=1``) into ``destination``.

    Its result record goes to a scratch folder beside ``destination``, never to ``results/``.
    """
    import nbclient
    import nbformat

    notebook = nbformat.read(source, as_version=4)
    scratch = destination.parent / "results_quick"
    scratch.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, RLCOURSE_QUICK="1", RLCOURSE_SEED=str(seed), RLCOURSE_RESULTS_DIR=str(scratch))
    env.setdefault("RERUN_ANALYTICS", "0")
    destination.parent.mkdir(parents=True, exist_ok=True)
    try:
        nbclient.NotebookClient(notebook, timeout=timeout_s, kernel_name="python3",
                                resources={"metadata": {"path": str(source.parent)}}).execute(env=env)
    finally:
        notebook.metadata.setdefault("rlcourse", {})["quick_mode"] = True
        nbformat.write(notebook, destination)
    return destination


def prepare_notebook(notebook, quick: bool = False):
    """A copy of an executed notebook made fit for a static page.

    Widget outputs cannot run without a kernel: the Rerun viewer becomes a note, other widgets
    (progress bars) keep their text form; the saved widget state goes. A quick-mode run says so.
    """
    import nbformat

    from rlcourse.saved_outputs import KEY

    notebook = copy.deepcopy(notebook)
    notebook.metadata.pop("widgets", None)
    for cell in notebook.cells:
        if cell.cell_type != "code":
            continue
        cell.source = without_markers(cell.source)
        outputs = []
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if WIDGET_VIEW in data:
                note = output.get("metadata", {}).get(KEY)
                if isinstance(note, dict) and note.get("when_gone"):  # the note it was displayed with
                    if note.get("on_site", True):
                        outputs.append(nbformat.v4.new_output("display_data", data=dict(note["when_gone"])))
                    continue
                text = "".join(data.get("text/plain", ""))
                if "show_rrd" in cell.source or "Viewer(" in text:
                    outputs.append(nbformat.v4.new_output("display_data", data={"text/html": RERUN_NOTE}))
                    continue
                output = copy.deepcopy(output)
                output["data"] = {k: v for k, v in data.items() if k != WIDGET_VIEW}
                if not output["data"]:
                    continue
            outputs.append(course_relative_output(output))
        cell.outputs = outputs
    if quick:
        first = next((i for i, c in enumerate(notebook.cells) if c.cell_type == "markdown"), -1)
        notebook.cells.insert(first + 1, nbformat.v4.new_markdown_cell(QUICK_NOTE))
    notebook.metadata.pop("rlcourse", None)
    return notebook


SOLUTION_MARKERS = ("# BEGIN SOLUTION", "# END SOLUTION", "# BEGIN FIX", "# END FIX")


def without_markers(source: str) -> str:
    """A solution cell's code without its marker lines (``# BEGIN SOLUTION`` ...): the page shows the code only."""
    return "\n".join(line for line in source.split("\n") if line.strip() not in SOLUTION_MARKERS)


def course_relative(text: str, root: Path = REPO_ROOT) -> str:
    """``text`` with the course folder's absolute path left out: ``/home/me/rlcourse/runs/00/x.rrd`` -> ``runs/00/x.rrd``."""
    for form in {str(root), root.as_posix()}:
        text = text.replace(form + "/", "").replace(form + os.sep, "").replace(form, ".")
    return text


def course_relative_output(output, root: Path = REPO_ROOT):
    """An output (stream or display) with every absolute path of the course folder made relative to it."""
    output = copy.deepcopy(output)
    if "text" in output:
        text = output["text"]
        output["text"] = course_relative("".join(text) if isinstance(text, list) else text, root)
    for mime, value in list(output.get("data", {}).items()):
        if mime.startswith("text/") or mime in ("application/json",) and isinstance(value, str):
            output["data"][mime] = course_relative("".join(value) if isinstance(value, list) else value, root)
    return output


MARKDOWN_LINK = re.compile(r"(!?)\[((?:[^\[\]]|\[[^\]]*\])*)\]\(\s*<?([^)\s>]+)>?(\s+\"[^\"]*\")?\s*\)")
HTML_LINK = re.compile(r'\b(href|src)="([^"]+)"')
MAX_COPIED_BYTES = 5_000_000


class LinkTargets:
    """The files outside the lessons that pages link to, copied into the site's sources at their place in the
    repository (``results/01_research.md``, ``CONTRIBUTING.md``, ``LICENSE``, an image), so that relative links
    work; a link to nothing the site can hold (a folder, a missing file, a file outside the course) becomes text.

    Markdown files copied so become pages, their own links followed the same way; :attr:`pages` lists them.
    """

    def __init__(self, src: Path, lesson_pages: dict[str, str], root: Path = REPO_ROOT):
        self.src, self.lesson_pages, self.root = src, lesson_pages, root
        self.pages: list[str] = []  # copied Markdown files, as documents (no suffix), for a hidden toctree
        self._done: set[Path] = set()

    def rewrite(self, text: str, source_dir: Path, page_dir: Path) -> str:
        """``text`` (Markdown, with HTML) of a page at ``page_dir`` in the site's sources whose links were
        written relative to ``source_dir`` in the repository."""
        def markdown(match: re.Match) -> str:
            bang, label, target, title = match.group(1), match.group(2), match.group(3), match.group(4) or ""
            new = self._target(target, source_dir, page_dir)
            if new is None:
                return label if not bang else (label or "")
            return f"{bang}[{label}]({new}{title})"

        def html_attribute(match: re.Match) -> str:
            new = self._target(match.group(2), source_dir, page_dir)
            return f'{match.group(1)}="{new if new is not None else "#"}"'

        return HTML_LINK.sub(html_attribute, MARKDOWN_LINK.sub(markdown, text))

    def _target(self, target: str, source_dir: Path, page_dir: Path) -> str | None:
        """The link to use for ``target`` (itself when it leaves the site's files alone), or None: text only."""
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith(("#", "/")):
            return target  # a URL, an anchor on the page, or a site path
        path, _, anchor = target.partition("#")
        anchor = f"#{anchor}" if anchor else ""
        resolved = Path(os.path.normpath(source_dir / path))
        try:
            relative = resolved.relative_to(self.root)
        except ValueError:
            return None
        if resolved.suffix == ".ipynb":
            page = self.lesson_pages.get(resolved.stem)
            if page is None or relative.parts[0] not in ("solutions", "notebooks"):
                return None
            return os.path.relpath(self.src / "notebooks" / page, page_dir).replace(os.sep, "/") + anchor
        if not resolved.is_file() or resolved.stat().st_size > MAX_COPIED_BYTES or relative.parts[0].startswith("."):
            return None
        destination = self.src / relative
        if resolved not in self._done:
            self._done.add(resolved)
            destination.parent.mkdir(parents=True, exist_ok=True)
            if resolved.suffix == ".md":
                text = self.rewrite(resolved.read_text(errors="replace"), resolved.parent, destination.parent)
                destination.write_text(text)
                self.pages.append(relative.with_suffix("").as_posix())
            elif not destination.exists():
                shutil.copy2(resolved, destination)
        return os.path.relpath(destination, page_dir).replace(os.sep, "/") + anchor


def start_page(readme: Path, results_dir: Path | None) -> str:
    """README.md as the site's start page, its results table (the README's :func:`headline_table`) rewritten from
    ``results_dir``."""
    from rlcourse.bench import headline_table, with_table
    from rlcourse.results import ResultsError, read_results

    text = readme.read_text()
    if results_dir is not None and results_dir.is_dir():
        try:
            text = with_table(text, headline_table(read_results(results_dir)))
        except ResultsError as error:
            print(f"note: results table kept from README ({error})", file=sys.stderr)
        except ValueError:
            pass  # a README without the table's markers: shown as it is
    return text


def missing_page(source: Path, seed: int) -> str:
    """The page of a lesson with no executed copy: its title and how to make one."""
    import nbformat

    title = f"Lesson {source.stem.replace('_', ' ')}"
    for cell in nbformat.read(source, as_version=4).cells:
        if cell.cell_type == "markdown" and cell.source.startswith("# "):
            title = cell.source.splitlines()[0][2:].strip()
            break
    return (f"# {title}\n\nThis lesson's executed notebook was not there when the site was built "
            f"(no `runs/bench/{source.stem}_seed{seed}.ipynb`). Make it with "
            f"`python -m rlcourse.bench {source.stem[:2]} --seeds {seed}` (full budget) or build the site "
            "with `python -m rlcourse.site --execute-missing` (quick mode), or open "
            f"`solutions/{source.name}` in JupyterLab.\n")


CONF_PY = '''\
# Written by python -m rlcourse.site: a Sphinx + MyST-NB build, offline.
project = "rlcourse"
author = "rlcourse"
copyright = "rlcourse"
extensions = ["myst_nb"]
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
root_doc = "index"
html_theme = "sphinx_book_theme"
html_title = "rlcourse: deep RL on a laptop CPU"
html_static_path = ["_static"]
html_css_files = ["rlcourse.css"]
html_theme_options = {{
    "show_toc_level": 2,
    "use_download_button": False,
    "home_page_in_toc": True,
}}
html_show_sourcelink = False
html_copy_source = False
# Notebooks come executed; outputs stay as they are (HTML videos included), stderr (warnings) goes.
nb_execution_mode = "off"
nb_output_stderr = "remove"
nb_merge_streams = True
nb_ipywidgets_js = {{}}
myst_enable_extensions = ["dollarmath", "amsmath", "html_image", "colon_fence"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header", "misc.highlighting_failure", "mystnb.unknown_mime_type"]
# MathJax from the site itself (copied from jupyter-server-mathjax), not from a CDN.
mathjax_path = "{mathjax}"
# That is MathJax 2 with the STIX-Web fonts only: MyST marks each section tex2jax_ignore (so that
# no stray $ is read as math) and each math node "math", which MathJax 2 is told to process.
mathjax2_config = {{
    "tex2jax": {{"processClass": "math|tex2jax_process|mathjax_process"}},
    "HTML-CSS": {{"availableFonts": ["STIX-Web"], "preferredFont": "STIX-Web", "webFont": "STIX-Web",
                 "imageFont": None}},
    "messageStyle": "none",
}}
'''

CSS = """\
/* rlcourse site: videos and wide tables fit the page */
video { max-width: 100%; height: auto; }
.cell_output table, .bd-article table { display: block; overflow-x: auto; }
/* MathJax's hidden MathML copy for screen readers asks for its TeX fonts (\\mathbb: MathJax_AMS), which the site does
   not ship (jupyter-server-mathjax has the STIX-Web ones only): a plain font there, the copy is never seen */
.MJX_Assistive_MathML, .MJX_Assistive_MathML * { font-family: serif !important; }
"""


def _mathjax_static() -> Path | None:
    try:
        import jupyter_server_mathjax
    except ImportError:
        return None
    folder = Path(jupyter_server_mathjax.__file__).parent / "static"
    return folder if (folder / "MathJax.js").is_file() else None


def build(output: Path, *, executed_dir: Path, seed: int = 0, lessons: list[str] | None = None,
          execute_missing: bool = False, results_dir: Path | None = REPO_ROOT / "results",
          readme: Path = REPO_ROOT / "README.md", quiet: bool = True) -> dict:
    """Build the site into ``output``; return ``{"index": path, "lessons": {...}, "missing": [...]}``.

    ``lessons`` maps each built lesson's stem to "executed" (the benchmark's copy) or "quick" (run
    here with ``execute_missing``); ``missing`` lists the stems with no executed copy.
    """
    import nbformat
    from sphinx.cmd.build import build_main

    output = Path(os.path.abspath(output))  # a link is not followed: check_output refuses it
    check_output(output)  # before minutes of building
    executed_dir = Path(executed_dir)
    built: dict[str, str] = {}
    missing: list[str] = []
    with tempfile.TemporaryDirectory(prefix="rlcourse_site_") as tmp:
        src = Path(tmp) / "src"
        (src / "notebooks").mkdir(parents=True)
        (src / "_static").mkdir()
        mathjax = _mathjax_static()
        if mathjax is not None:
            shutil.copytree(mathjax, src / "_static" / "mathjax")
            mathjax_path = "mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full"
        else:  # no local copy: math shows as TeX source, and nothing is fetched
            print("note: jupyter-server-mathjax is not installed: equations show as TeX", file=sys.stderr)
            mathjax_path = "mathjax-missing.js"
        (src / "_static" / "rlcourse.css").write_text(CSS)
        (src / "conf.py").write_text(CONF_PY.format(mathjax=mathjax_path))

        toc = []
        for source in lesson_sources(lessons):
            path = executed_copy(source, executed_dir, seed)
            quick = False
            if path is None and execute_missing:
                print(f"executing {source.name} in quick mode (no executed copy in {executed_dir}) ...",
                      file=sys.stderr, flush=True)
                start = time.perf_counter()
                path = execute_quick(source, output.parent / f"{output.name}_executed" / source.name, seed=seed)
                print(f"  done in {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
                quick = True
            if path is None:
                missing.append(source.stem)
                (src / "notebooks" / f"{source.stem}.md").write_text(missing_page(source, seed))
            else:
                notebook = read_executed(path, seed)
                quick = quick or bool(notebook.metadata.get("rlcourse", {}).get("quick_mode"))
                nbformat.write(prepare_notebook(notebook, quick=quick), src / "notebooks" / source.name)
                built[source.stem] = "quick" if quick else "executed"
            toc.append(f"notebooks/{source.stem}")

        page = start_page(readme, results_dir)
        # README's links to notebooks/NN_name.ipynb go to the lesson's page (the notebook, or the
        # page saying it is missing); lessons not chosen (--lessons) become plain text. Links to other
        # files of the course (research notes, CONTRIBUTING.md, LICENSE, images) get a copy in the site.
        pages = {p.stem: p.name for p in (src / "notebooks").iterdir()}
        targets = LinkTargets(src, pages)
        for lesson_page in sorted((src / "notebooks").glob("*.ipynb")):
            lesson = nbformat.read(lesson_page, as_version=4)
            for cell in lesson.cells:
                if cell.cell_type == "markdown":
                    cell.source = targets.rewrite(cell.source, REPO_ROOT / "solutions", lesson_page.parent)
            nbformat.write(lesson, lesson_page)
        page = targets.rewrite(page, readme.parent, src)
        page += "\n\n```{toctree}\n:hidden:\n:caption: Lessons\n\n" + "\n".join(toc) + "\n```\n"
        if targets.pages:
            page += "\n```{toctree}\n:hidden:\n:caption: Notes\n\n" + "\n".join(targets.pages) + "\n```\n"
        (src / "index.md").write_text(page)

        # Built inside the temp folder (MyST-NB writes output files beside the HTML folder), then moved.
        html = Path(tmp) / "build" / "html"
        args = ["-b", "html", "-j", "1", str(src), str(html), "-d", str(Path(tmp) / "build" / "doctrees")]
        if quiet:
            args.insert(0, "-q")
        status = build_main(args)
        if status != 0:
            raise RuntimeError(f"sphinx-build failed with status {status}")
        for leftover in (".buildinfo", ".buildinfo.bak", "_sources"):
            path = html / leftover
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        _swap_in(html, output)
    return {"index": output / "index.html", "lessons": built, "missing": missing}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rlcourse.site", description=__doc__.split("\n")[0])
    parser.add_argument("--executed", type=Path, default=REPO_ROOT / "runs" / "bench",
                        help="folder of executed notebooks NN_name_seed<S>.ipynb (default: runs/bench)")
    parser.add_argument("--seed", type=int, default=0, help="which seed's executed copies to use (default: 0)")
    parser.add_argument("--output", type=Path, default=REPO_ROOT / "runs" / "site", help="default: runs/site")
    parser.add_argument("--lessons", nargs="+", help="lesson numbers such as 00 02 (default: all)")
    parser.add_argument("--execute-missing", action="store_true",
                        help="execute, in quick mode, each lesson that has no executed copy")
    parser.add_argument("--results-dir", type=Path, default=REPO_ROOT / "results",
                        help="where the results table comes from (default: results/)")
    parser.add_argument("--verbose", action="store_true", help="show Sphinx's own output")
    args = parser.parse_args(argv)
    try:
        summary = build(args.output, executed_dir=args.executed, seed=args.seed, lessons=args.lessons,
                        execute_missing=args.execute_missing, results_dir=args.results_dir, quiet=not args.verbose)
    except SiteError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for stem, kind in summary["lessons"].items():
        print(f"  {stem}: {'quick-mode run' if kind == 'quick' else 'executed copy'}")
    if summary["missing"]:
        print(f"missing (no executed copy in {args.executed}; see --execute-missing): "
              + ", ".join(summary["missing"]), file=sys.stderr)
    print(f"site: {summary['index']}  (open it, or: python -m http.server -d {args.output} -b 127.0.0.1)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
