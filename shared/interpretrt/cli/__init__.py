"""The `interpret` command line: one Typer app, its commands grouped by topic in sibling modules."""
