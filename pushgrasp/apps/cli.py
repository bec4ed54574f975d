"""How the Hydra apps meet their user: one line for a mistake, exit status 2, a plain ``--help``.

``@hydra_app(name, config)`` turns a task function into the app's console entry point:

- A user's mistake (an unknown key, a bad value, a missing file, a test case that cannot be
  played, a missing optional extra, a checkpoint that is not one) prints one line,
  ``<app>: <what is wrong and how to fix it>``, and exits with status 2 (as argparse does). The
  traceback appears with ``HYDRA_FULL_ERROR=1`` or ``verbose=true``; a bug always shows it.
- Unknown keys fail whether or not they are appended: Hydra accepts ``+foo=1`` (its own hint
  for ``foo=1``) into a structured config without complaint, so every key of the composed config
  is checked against its schema before the app runs.
- ``--help`` lists each group's options spelled as they are chosen (``scenario=challenging/00``,
  not Hydra's ``scenario/challenging: 00``), then the composed config (``--cfg job``).

Hydra prints its own errors and exits with status 1 unless ``HYDRA_FULL_ERROR`` is set, in which
case it raises them; the entry point sets it while Hydra runs so that it can word them itself.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import fields, is_dataclass
from importlib import resources
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from pushgrasp.apps.config import CONFIG_MODULE, CONFIG_PATH

USAGE_ERROR = 2  # exit status of a user's mistake (argparse's)
# keys that were renamed (one name per concept across the robot backends): old -> new
RENAMED_KEYS = {"robot.arm.contact_stop_force": "robot.contact_stop_force"}
_TRUE = ("true", "yes", "on", "1")


class UserError(Exception):
    """A mistake in what the user gave; its message names the thing and the fix."""


def user_errors() -> tuple[type[BaseException], ...]:
    """Exceptions a user's input causes: reported in one line, never with a traceback."""
    from omegaconf.errors import MissingMandatoryValue

    from pushgrasp.hal.interfaces import HardwareError

    types: list[type[BaseException]] = [UserError, ValueError, FileNotFoundError,
                                        FileExistsError, MissingMandatoryValue, HardwareError]
    checkpoint = sys.modules.get("pushgrasp.learning.checkpoint")  # loaded: it may have raised
    if checkpoint is not None:  # (not imported here: that would load torch to word an error)
        types.append(checkpoint.CheckpointError)
    return tuple(types)


def _is_user_error(exc: BaseException) -> bool:
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    if type(exc).__name__ == "SimulationFault":  # the simulator's fault is ours to debug
        return False
    return isinstance(exc, user_errors() + (HydraException, OmegaConfBaseException))


_VERBOSE: list[bool] = []  # set by a running hydra_app entry point (it sets HYDRA_FULL_ERROR)


def exit_on_user_error(app: str, fn: Callable[..., Any], *args: Any) -> Any:
    """Run ``fn(*args)``; a user's mistake prints one line and exits with status 2."""
    try:
        return fn(*args)
    except Exception as exc:
        verbose = _VERBOSE[-1] if _VERBOSE else verbose_requested(sys.argv[1:])
        if verbose or not _is_user_error(exc):
            raise
        print(f"{app}: {one_line(app, exc)}", file=sys.stderr)
        raise SystemExit(USAGE_ERROR) from None


def verbose_requested(argv: Sequence[str]) -> bool:
    """``HYDRA_FULL_ERROR=1`` in the environment or ``verbose=true`` on the command line."""
    if os.environ.get("HYDRA_FULL_ERROR", "").strip().lower() in _TRUE:
        return True
    for arg in argv:
        key, eq, value = arg.lstrip("+").partition("=")
        if eq and key == "verbose" and value.strip().lower() in _TRUE:
            return True
    return False


def _first_line(text: str) -> str:
    return next((ln.strip() for ln in str(text).splitlines() if ln.strip()), "")


def one_line(app: str, exc: BaseException) -> str:
    """The message of a user's mistake, in one line ending with its fix."""
    from hydra.errors import (
        ConfigCompositionException,
        MissingConfigException,
        OverrideParseException,
    )
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError

    see = f"`{app} --help` lists the groups and every key"
    if isinstance(exc, MissingConfigException):
        missing = exc.missing_cfg_file or _first_line(str(exc))
        group, _, option = str(missing).rpartition("/")
        if exc.options:
            return (f"{group}={option}: no such option; choose one of "
                    f"{', '.join(sorted(exc.options))}")
        return f"{missing}: no such config ({see})"
    if isinstance(exc, OverrideParseException):
        why = [ln for ln in exc.message.splitlines() if ln.strip() and "hydra.cc" not in ln]
        return f"cannot read {exc.override!r}: {why[-1].strip() if why else ''} (write key=value)"
    if isinstance(exc, UnknownKeys):
        return str(exc)
    cause = exc.__cause__
    if isinstance(exc, ConfigCompositionException | ConfigKeyError | ConfigAttributeError):
        key_error = cause if isinstance(cause, ConfigKeyError | ConfigAttributeError) else exc
        if isinstance(key_error, ConfigKeyError | ConfigAttributeError) and (
                " not in " in str(key_error) or "not found" in str(key_error)):
            key = key_error.full_key or key_error.key or "?"
            if key in RENAMED_KEYS:
                return renamed(str(key))
            return f"unknown key {key!r}: {app} has no such setting; {see}"
        if cause is not None:  # "Error merging override iterations=abc" <- ValidationError
            what = _first_line(str(exc)).removeprefix("Error merging override ")
            return f"{what}: {_first_line(str(cause))} ({see})"
    return " ".join(str(exc).split()) or type(exc).__name__


class UnknownKeys(UserError):
    """Keys of the composed config that its schema does not have (e.g. from ``+foo=1``)."""


def renamed(key: str) -> str:
    """The one-line message for a key of ``RENAMED_KEYS``, naming its new spelling."""
    new = RENAMED_KEYS[key]
    return (f"{key} is now {new}, one key for every robot backend: set {new}=... instead "
            f"(and in the config.yaml of a run made before)")


def unknown_keys(cfg: Any, prefix: str = "") -> list[str]:
    """Dotted keys of ``cfg`` that the dataclass schema of their node does not declare."""
    out: list[str] = []
    if isinstance(cfg, DictConfig):
        typ = OmegaConf.get_type(cfg)
        declared = {f.name for f in fields(typ)} if typ is not None and is_dataclass(typ) else None
        for key in cfg.keys():
            name = f"{prefix}{key}"
            if declared is not None and key not in declared:
                out.append(name)
                continue
            child = cfg._get_node(key)
            if isinstance(child, DictConfig | ListConfig) and not child._is_none():
                out.extend(unknown_keys(child, name + "."))
    elif isinstance(cfg, ListConfig) and not cfg._is_none():
        for i, item in enumerate(cfg._iter_ex(resolve=False)):
            if isinstance(item, DictConfig) and not item._is_none():
                out.extend(unknown_keys(item, f"{prefix}{i}."))
    return out


def reject_unknown_keys(app: str, cfg: DictConfig) -> None:
    bad = unknown_keys(cfg)
    old = [k for k in bad if k in RENAMED_KEYS]
    if old:
        raise UnknownKeys(renamed(old[0]))
    if bad:
        keys = ", ".join(repr(k) for k in bad)
        raise UnknownKeys(f"unknown key{'s' if len(bad) > 1 else ''} {keys}: {app} has no such "
                          f"setting, appended with + or not; `{app} --help` lists every key")


# -- --help ----------------------------------------------------------------------------------
def group_options(group: str) -> list[str]:
    """Every option of a config group, spelled as chosen on the command line (``a/b``)."""
    root = resources.files(CONFIG_MODULE).joinpath(group)
    out: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        for child in node.iterdir():
            if child.is_dir():
                walk(child, f"{prefix}{child.name}/")
            elif child.name.endswith(".yaml"):
                out.append(prefix + child.name[: -len(".yaml")])

    walk(root, "")
    return sorted(out)


def app_groups(config_name: str) -> list[str]:
    """The groups an app's config chooses from (its defaults list, schemas left out)."""
    text = resources.files(CONFIG_MODULE).joinpath(f"{config_name}.yaml").read_text()
    cfg = OmegaConf.create(text)
    if not isinstance(cfg, DictConfig):
        raise ValueError(f"{config_name}.yaml must hold a mapping (defaults: ...), not a list")
    defaults = cfg.get("defaults", [])
    groups = []
    for entry in defaults:
        if isinstance(entry, DictConfig):
            for key in entry.keys():
                group = str(key).split("@")[0].removeprefix("override ").strip()
                if not group.startswith("schema") and group not in groups:
                    groups.append(group)
    return groups


def usage_of(doc: str) -> str:
    """The head of an app's docstring: its first paragraph and the command lines under it."""
    paragraphs = doc.strip().split("\n\n")
    head = [paragraphs[0]]
    for para in paragraphs[1:]:
        if not para.startswith("    "):
            break
        head.append(para)
    return "\n\n".join(head)


def help_text(app: str, config_name: str, usage: str) -> str:
    lines = [usage_of(usage), "", "Groups (group=option):"]
    for group in app_groups(config_name):
        lines.append(f"  {group}: {', '.join(group_options(group))}")
    lines += ["", "Any key below can be set with key=value; an unknown key fails, appended with",
              "+ or not. A mistake prints one line and exits with status 2; verbose=true or",
              "HYDRA_FULL_ERROR=1 shows its traceback. Hydra's own options: --hydra-help.", "",
              "Config:"]
    return "\n".join(lines)


# -- the entry point -------------------------------------------------------------------------
def hydra_app(app: str, config_name: str, usage: str | None = None
              ) -> Callable[[Callable[[DictConfig], Any]], Callable[[], Any]]:
    """Decorator: the console entry point of a Hydra app (see module doc).

    ``usage`` heads ``--help`` (default: the task function's module docstring)."""
    import hydra

    def wrap(task: Callable[[DictConfig], Any]) -> Callable[[], Any]:
        @functools.wraps(task)
        def checked(cfg: DictConfig) -> Any:
            def run() -> Any:
                reject_unknown_keys(app, cfg)
                return task(cfg)

            return exit_on_user_error(app, run)

        hydra_main = hydra.main(version_base="1.3", config_path=CONFIG_PATH,
                                config_name=config_name)(checked)

        def entry() -> Any:
            argv = sys.argv[1:]
            if "--help" in argv or "-h" in argv:
                doc = usage or sys.modules[task.__module__].__doc__ or app
                print(help_text(app, config_name, doc), flush=True)
                sys.argv = [sys.argv[0], *[a for a in argv if a not in ("--help", "-h")],
                            "--cfg", "job"]
            verbose = verbose_requested(argv)
            saved = os.environ.get("HYDRA_FULL_ERROR")
            os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises its errors to us (module doc)
            _VERBOSE.append(verbose)
            try:
                return hydra_main()
            except Exception as exc:
                if verbose or not _is_user_error(exc):
                    raise
                print(f"{app}: {one_line(app, exc)}", file=sys.stderr)
                raise SystemExit(USAGE_ERROR) from None
            finally:
                _VERBOSE.pop()
                if saved is None:
                    os.environ.pop("HYDRA_FULL_ERROR", None)
                else:
                    os.environ["HYDRA_FULL_ERROR"] = saved

        entry.task = task  # type: ignore[attr-defined]
        entry.__doc__ = task.__doc__
        return entry

    return wrap
