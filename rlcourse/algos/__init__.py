"""Reference implementations of what each lesson builds; later lessons import them instead of copying."""
