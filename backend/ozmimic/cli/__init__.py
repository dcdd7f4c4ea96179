"""The `ozmimic` command line: one module per command group, assembled here.

Commands import what they run inside their own function: `ozmimic --help` and the
quick commands must not pay for loading the service (FastAPI, numpy, the science).
"""

from __future__ import annotations

import typer

from ozmimic.cli import db, model, token, user
from ozmimic.cli.experiment import app as experiment_app
from ozmimic.cli.serve import openapi, serve
from ozmimic.cli.simulate import robot_sim
from ozmimic.cli.worker import worker

app = typer.Typer(help="ozmimic: a Wizard-of-Oz console that learns.", no_args_is_help=True)
app.command()(serve)
app.command()(worker)
app.command()(openapi)
app.command("robot-sim")(robot_sim)
app.add_typer(db.app, name="db")
app.add_typer(token.app, name="token")
app.add_typer(user.app, name="user")
app.add_typer(model.app, name="model")
app.add_typer(experiment_app, name="experiment")


@app.command()
def version() -> None:
    """Print the version."""
    from ozmimic import __version__

    typer.echo(__version__)
