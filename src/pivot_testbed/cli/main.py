"""The `pivot` command line (filled in below)."""

import typer

app = typer.Typer()
