"""Optional extras (``pyproject.toml``): a feature whose package is not installed ends in one line that names
the extra and the pip command, for an installed wheel and for a checkout."""

from __future__ import annotations

import importlib
from types import ModuleType


class MissingExtra(ImportError, ValueError):
    """An optional package is not installed. A ``ValueError`` too, so every command prints it as its one
    ``error:`` line, as it does a bad setting."""


def install_hint(extra: str) -> str:
    return f"pip install 'bepal_zoo[{extra}]' (in a checkout: pip install -c constraints.txt -e '.[{extra}]')"


def missing_extra(feature: str, extra: str, error: ImportError) -> MissingExtra:
    """The error for ``feature`` failing on ``error`` (the import of a package of ``extra``)."""
    package = (error.name or str(error)).split(".")[0]  # what pip installs: imageio, not imageio.v2
    return MissingExtra(f"{feature} needs {package}, which is not installed: {install_hint(extra)}")


def require(module: str, extra: str, feature: str) -> ModuleType:
    """``module`` imported, or :class:`MissingExtra` naming ``extra`` (e.g. ``require("matplotlib.pyplot",
    "plots", "plotting")``)."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise missing_extra(feature, extra, error) from None


#: the simulators that come from an optional package: {game module: (package, how to install it)}
SIMULATORS = {
    "bepal_envs.warehouse": ("rware", install_hint("rware")),
    "bepal_envs.football": ("gfootball", "scripts/install_football.sh in a checkout (it builds the engine)"),
}


def require_simulator(env_id: str) -> None:
    """Fail at once, in this process, where ``env_id``'s simulator is not installed (its worker processes
    would each fail with a traceback)."""
    from bepal_envs import get_spec

    package, hint = SIMULATORS.get(get_spec(env_id).game.__module__, (None, ""))
    if package is not None:
        try:
            importlib.import_module(package)
        except ImportError as error:
            raise MissingExtra(f"{env_id} needs {error.name or package}, which is not installed: {hint}") from None


def pyplot(feature: str = "plotting") -> ModuleType:
    """matplotlib's ``pyplot`` on the file-only Agg backend (no display on a training machine)."""
    matplotlib = require("matplotlib", "plots", feature)
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", "plots", feature)
