"""sphsolid: unified SPH simulation of deformable solids interacting with fluids."""


def _version() -> str:
    """pyproject.toml's version, the one place it is written: from the installed package's
    metadata, or, in a source tree that is not installed, from the file itself."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sphsolid")
    except PackageNotFoundError:
        import tomllib
        from pathlib import Path

        try:
            with open(Path(__file__).resolve().parent.parent / "pyproject.toml", "rb") as fh:
                return str(tomllib.load(fh)["project"]["version"])
        except (OSError, KeyError, TypeError, ValueError):
            return "0+unknown"


__version__ = _version()
