"""train.py's command line, checked whole before Hydra runs: every job of it, one line per error.

Hydra composes a run's config only once it has started the run, and a sweep's jobs only once
it has made the sweep folder; its own parse and type errors are multi-line reports with exit
code 1. :func:`check_command_line` composes every job first, with Hydra's own parser, sweeper
expansion and compose API, and turns the first failure into one line naming the key (and, for
a sweep, the job): ``error: epochs: must be an integer, got 1.5``, exit code 2, before any
directory exists. Nothing here imports torch until the task's env class is checked
(:func:`check_env`), once every key is; then the replay's size against the memory available
(``memory_check``, exit code 6).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra._internal.utils import get_args_parser
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException
from omegaconf import DictConfig, OmegaConf, open_dict, read_write
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    OmegaConfBaseException,
    ValidationError,
)

from ber_torchrl.config import Config, ConfigError
from ber_torchrl.config.loggers import check_logger_packages
from ber_torchrl.launch import prepare, task_config, task_config_dir
from ber_torchrl.memory_check import check_memory
from ber_torchrl.origin import pin_dispatch

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
#: Hydra flags that answer without running a job (help, the composed config, completion).
_NO_RUN_FLAGS = ("help", "hydra_help", "cfg", "info", "shell_completion", "experimental_rerun")
_TYPE_WORDS = {
    "Integer": "an integer",
    "Float": "a number",
    "String": "a string",
    "is not a valid bool": "true or false",
    "is not a ListConfig": "a list such as [0, 100]",
    "is not a DictConfig": "a group of keys",
}


def jobs(overrides: Sequence[str], multirun: bool) -> list[list[str]]:
    """The overrides of each job: one job, or a sweep's cross product (Hydra's BasicSweeper)."""
    parser = OverridesParser.create()
    parsed = []
    for override in overrides:
        try:
            parsed += parser.parse_overrides([override])
        except HydraException as error:
            raise ConfigError(f"{override}: not a valid override ({_first_line(error)})") from None
    if not multirun:
        return [list(overrides)]
    return [list(job) for job in BasicSweeper.split_arguments(parsed, None)[0]]


def check_command_line(argv: Sequence[str], config_name: str = "config") -> None:
    """Compose and check every job of ``train.py``'s ``argv`` (without the program name), as
    Hydra will; raise :class:`ConfigError` with one line for the first bad one."""
    args, _ = get_args_parser().parse_known_args(list(argv))
    if any(getattr(args, flag, None) for flag in _NO_RUN_FLAGS):
        return
    try:
        job_overrides = jobs(args.overrides, args.multirun)
    except HydraException as error:  # a sweep the basic sweeper cannot expand
        raise ConfigError(_first_line(error)) from None
    if args.config_dir is not None:
        job_overrides = [with_config_dir(o, args.config_dir) for o in job_overrides]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for number, overrides in enumerate(job_overrides):
            try:
                _check_job(config_name, overrides, number, args.multirun)
            except ConfigError as error:
                if not args.multirun:
                    raise
                own = " ".join(o for o in overrides if not o.lstrip("+~").startswith("hydra"))
                raise ConfigError(f"job {number} of the sweep ({own}): {error}") from None


def compose_config(
    config_name: str, overrides: list[str], return_hydra_config: bool = False
) -> DictConfig:
    """Hydra's ``compose`` (under ``initialize_config_dir``), with its and OmegaConf's
    multi-line errors turned into one :class:`ConfigError` line naming the key."""
    try:
        return compose(config_name, overrides=overrides, return_hydra_config=return_hydra_config)
    except (HydraException, OmegaConfBaseException) as error:
        raise ConfigError(_rephrase(error, config_name, overrides)) from None


def _check_job(config_name: str, overrides: list[str], number: int, multirun: bool) -> None:
    cfg = compose_config(config_name, overrides, return_hydra_config=True)
    with read_write(cfg), open_dict(cfg):
        cfg.hydra.job.num = number
        if multirun:
            if not str(cfg.hydra.sweep.dir).strip():
                raise ConfigError("hydra.sweep.dir: an empty path; give a directory")
            _check_timeout(cfg)
            run_dir = str(Path(str(cfg.hydra.sweep.dir)) / str(cfg.hydra.sweep.subdir))
        else:
            run_dir = str(cfg.hydra.run.dir)
    config = prepare(task_config(cfg), overrides, run_dir, task_config_dir(cfg.hydra)).config
    check_logger_packages(config.logger)
    pin_dispatch(config.reproducible)  # before check_env loads torch
    check_env(config)
    check_memory(config)


def _check_timeout(cfg: DictConfig) -> None:
    """A submitit launcher's ``timeout_min`` leaves its jobs time to run: at 0 Slurm or the
    local launcher kills each at once, and submitit answers with a traceback."""
    timeout = OmegaConf.select(cfg, "hydra.launcher.timeout_min", default=None)
    if timeout is not None and timeout <= 0:
        raise ConfigError(f"hydra.launcher.timeout_min: must be > 0, got {timeout}")


def with_config_dir(overrides: list[str], config_dir: str) -> list[str]:
    """``--config-dir DIR`` (a user's own ``task/*.yaml``) as the compose API takes it: first
    in ``hydra.searchpath``, before the entries the command line gives there."""
    path = Path(config_dir).absolute()
    if not path.is_dir():
        raise ConfigError(f"--config-dir: {path} is not a directory")
    parser, given = OverridesParser.create(), []
    kept = []
    for override in overrides:
        if parser.parse_override(override).key_or_group == "hydra.searchpath":
            given += list(parser.parse_override(override).value())
        else:
            kept.append(override)
    entries = ",".join(repr(str(entry)) for entry in [f"file://{path}", *given])
    return [*kept, f"hydra.searchpath=[{entries}]"]


def check_env(config: Config) -> None:
    """The task's env class imports and has what the run will call on it, checked on the
    class (``build.check_env_class``), and the learner's and the replay's factories take
    their keys (``build.check_factories``); torch loads here, as the run would load it next."""
    from ber_torchrl.build import check_env_class, check_factories

    check_factories(config.algo)
    check_env_class(config.task, config.algo)


def _first_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def _causes(error: BaseException) -> list[BaseException]:
    chain = []
    while error is not None and error not in chain:
        chain.append(error)
        error = error.__cause__ or error.__context__
    return chain


def _rephrase(error: BaseException, config_name: str, overrides: list[str]) -> str:
    """One line for a composition error of Hydra or OmegaConf, naming the key."""
    if isinstance(error, MissingConfigException) and error.options:
        group, _, option = str(error.missing_cfg_file or "").rpartition("/")
        options = sorted(error.options)
        close = difflib.get_close_matches(option, options, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        return f"{group}: no option {option!r} in conf/{group}/{hint}; one of {', '.join(options)}"
    for cause in _causes(error):
        key = getattr(cause, "full_key", None)
        if not key:
            continue
        if isinstance(cause, ConfigKeyError | ConfigAttributeError):
            return f"{key}: not a config key{_did_you_mean(key, config_name, overrides)}"
        if isinstance(cause, ValidationError):
            given = _given_value(key, overrides)
            for word, kind in _TYPE_WORDS.items():
                if word in str(cause):
                    return f"{key}: must be {kind}, got {given}"
            return f"{key}: {_first_line(cause)}"
    return _first_line(error)


def _given_value(key: str, overrides: list[str]) -> str:
    """The value of ``key`` (or of the list holding ``key[i]``) as typed on the command line."""
    base = key.split("[")[0]
    for override in reversed(overrides):
        name, _, value = override.partition("=")
        if name.lstrip("+~") == base:
            return value
    return "?"


def _did_you_mean(key: str, config_name: str, overrides: list[str]) -> str:
    """`` (did you mean <close key>?)`` from the keys beside ``key`` in the composed config."""
    parent, _, leaf = key.rpartition(".")
    others = [o for o in overrides if not o.partition("=")[0].lstrip("+~").startswith(key)]
    try:
        cfg: DictConfig = compose(config_name, overrides=others)
    except (HydraException, OmegaConfBaseException):
        return ""
    node = OmegaConf.select(cfg, parent) if parent else cfg
    names = list(node.keys()) if isinstance(node, DictConfig) else []
    close = difflib.get_close_matches(leaf, [str(n) for n in names], n=1)
    return f" (did you mean {parent + '.' if parent else ''}{close[0]}?)" if close else ""
