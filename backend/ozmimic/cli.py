"""The `ozmimic` command line."""

import typer

app = typer.Typer(help="ozmimic: a Wizard-of-Oz console that learns.", no_args_is_help=True)


@app.command()
def serve(
    host: str = typer.Option("127.0.0.1", help="Interface to bind."),
    port: int = typer.Option(8000, help="TCP port."),
) -> None:
    """Run the API server and the wizard console."""
    import uvicorn
    from fastapi import FastAPI

    api = FastAPI(title="ozmimic")

    @api.get("/health")
    def health() -> dict[str, str]:
        return {"status": "ok"}

    uvicorn.run(api, host=host, port=port)


@app.command()
def version() -> None:
    """Print the version."""
    from ozmimic import __version__

    typer.echo(__version__)
