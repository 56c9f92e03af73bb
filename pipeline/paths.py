"""Where the project's configs are: the checkout's top-level ``conf/``, or the copy an installed wheel carries
(``legsim/conf``)."""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent.parent


def conf_dir() -> Path:
    """The folder holding ``config.yaml`` and the config groups."""
    for candidate in (_HERE / "conf", _HERE / "legsim" / "conf"):
        if (candidate / "config.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"legsim's configs (conf/config.yaml) are in neither {_HERE / 'conf'} nor "
        f"{_HERE / 'legsim' / 'conf'}: reinstall the package"
    )


CONF_DIR = conf_dir()
