"""How far an env is from the reversible case: the paper's K (Eq. 2) on the twins BER stores.

Eq. 2 asks of f that the twin's action ã_t = f(s_t, a_t, s_{t+1}), taken at s_{t+1}, bring
the env back near s_t: ‖s_{b,t} − s_t‖ ≤ K·‖s_{t+1} − s_t‖, s_{b,t} the real outcome. BER
assumes K < 1; K = 0 is the reversible case, where R_b holds real transitions. Here each
twin (s_{t+1}, ã_t, s_t) that R_b would store (``BackStep``, cut at its goal as configured)
is re-stepped by the env itself (``envs.protocols.Restep``), giving K per twin
(``transforms.twin_filter.twin_k``, which R_b's twin filter reuses). K is measured in the
goal space (the achieved goal: every env has one, and it is metric) and in each space where
the env vouches for its re-step (``restep_spaces``). A twin that does not move there
(s_{t+1} = s_t) has no K: it is counted apart. The verdict reads the goal space's median
(:func:`verdict`). The same ratio on the forward transitions themselves, re-stepped, is the
re-step's own error: 0 where the env sets its whole state, a floor under the twins' K where it
cannot (Fetch's arm). K is given twice: on the twins as the paper builds them (forward
velocities), and on the time-reversed twins (``algo.ber.time_reversal=true``: both states
seen running backwards, ``env.time_reversed``, and f reading them so).

    python -m ber_torchrl.reversibility [--config-dir DIR] task=<task> [episodes=16] [seed=0]
        [threads=1] [device=cpu] [task.<key>=…] [algo.ber.cut_at_goal=false]
    python -m ber_torchrl.reversibility policy=<run dir> [episodes=16] [seed=0] [threads=1]
        [algo.ber.cut_at_goal=false]

The task is composed from ``conf/`` as ``train.py`` composes it (with ``algo=ber``), and from
``--config-dir``'s ``task/`` first where given, as ``train.py --config-dir`` does; the
trials are ``episodes`` forward trials side by side (``trials.run_trial``: fresh starts and
goals, the env's ``max_steps``), under uniform random actions drawn from ``seed``, the env
seeded with ``seed`` too. ``policy=<run dir>`` measures K on the twins of a finished run's
own greedy episodes instead: its task and settings are the run's ``config.yaml``, its policy
the run's final networks, as ``evaluate`` loads them (on the CPU). Bad input (a key, a task,
an env without f or without a re-step, a key this command does not read) stops it with one
line naming the key, exit code 2, before any trial.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from hydra import initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import RandomPolicy

from ber_torchrl.build import check_env_class, env_from_config
from ber_torchrl.command_line import CONF_DIR, compose_config, jobs, with_config_dir
from ber_torchrl.config import AlgoConfig, Config, ConfigError, register_configs, validate
from ber_torchrl.envs.protocols import Restep, env_factory
from ber_torchrl.envs.reversible import missing_methods
from ber_torchrl.evaluation.controllers import load_controller
from ber_torchrl.evaluation.protocol import greedy_trial
from ber_torchrl.evaluation.runs import RunError, check_run_dir
from ber_torchrl.launch import fail
from ber_torchrl.replay.transitions import valid_transitions
from ber_torchrl.saved_config import load_run_config
from ber_torchrl.transforms import BackStep
from ber_torchrl.transforms.twin_filter import GOAL_SPACE, twin_k
from ber_torchrl.trials import run_trial

#: The verdict's bounds on the goal space's K: every K below ``EXACT`` (0.000 as the table
#: prints it) is f undoing every step, float rounding aside, which a short step of a float32
#: state magnifies to K ~ 1e-5; a median below ``NEAR``, a twin within a quarter of its step.
EXACT = 5e-4
NEAR = 0.25
#: The keys of this command beside the config's, with their defaults.
OWN_KEYS = {"episodes": 16, "policy": None}
#: The config's keys (or groups of keys) that the measurement reads; a run's other keys
#: (``resume``, ``epochs``, the learner's) are refused, not ignored.
USED_KEYS = ("task", "seed", "threads", "device", "algo.ber.cut_at_goal", "hydra.searchpath")
#: Those that ``policy=<run dir>`` leaves to the command line: the run sets the task, and
#: evaluation runs on the CPU.
POLICY_KEYS = ("seed", "threads", "algo.ber.cut_at_goal")
CONFIG_DIR_FLAGS = ("--config-dir", "-cd")


# -- the twins' trials ---------------------------------------------------------------


def random_trials(env: EnvBase, seed: int) -> TensorDictBase:
    """One forward trial per row of ``env`` under uniform random actions drawn from ``seed``
    (in a fork of torch's generator, which the action specs draw from)."""
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(seed)
        return run_trial(env, RandomPolicy(env.action_spec))


# -- what K says --------------------------------------------------------------------------


def figures(k: torch.Tensor) -> dict[str, float]:
    """The distribution of K over twins: their number, those without K (``undefined``), the
    median, 95th percentile and largest K, and the share with K < 1 (Eq. 2 holds)."""
    measured = k[~k.isnan()]
    out = {"twins": k.numel(), "undefined": k.numel() - measured.numel()}
    if measured.numel():
        q = torch.quantile(measured, torch.tensor([0.5, 0.95], dtype=measured.dtype))
        out |= {"median": q[0].item(), "p95": q[1].item(), "max": measured.max().item()}
        out["below_1"] = (measured < 1).double().mean().item()
    return out


def row(name: str, k: torch.Tensor) -> str:
    """A markdown row of :data:`TABLE_HEAD` for the K of one space."""
    f = figures(k)
    if "median" not in f:
        return f"| {name} | {f['twins']} | {f['undefined']} | – | – | – | – |"
    return (
        f"| {name} | {f['twins']} | {f['undefined']} | {f['median']:.3f} | {f['p95']:.3f} "
        f"| {f['max']:.3f} | {100 * f['below_1']:.1f} % |"
    )


TABLE_HEAD = (
    "| K measured on | transitions | no K (did not move) | median | 95th pct | max | K < 1 |",
    "|---|---|---|---|---|---|---|",
)


def verdict(k: torch.Tensor) -> str:
    """How far from the reversible case, in one line, from the goal space's K: ``reversible``
    (every K below :data:`EXACT`), ``nearly`` (median below :data:`NEAR`), ``partly`` (median
    below 1: Eq. 2 holds for most twins) or ``not reversible`` (median 1 or more)."""
    f = figures(k)
    if "median" not in f:
        return "no verdict: no twin moved in goal space, so none has a K"
    if f["max"] < EXACT:
        return "reversible: f undoes every step (K = 0 on every twin); R_b holds real transitions"
    median = f["median"]
    if median < NEAR:
        kind, meaning = "nearly reversible", "R_b's twins are close to real transitions"
    elif median < 1:
        kind, meaning = "partly reversible", "R_b's twins are approximate, BER's help bounded"
    else:
        kind = "not reversible under this f"
        meaning = "a twin ends farther from s_t than its step moved: BER may not help, or hurt"
    return f"{kind}: median K {median:.2f}, K < 1 for {100 * f['below_1']:.0f} %; {meaning}"


# -- the command ----------------------------------------------------------------------------


def _lacks(env: object) -> str | None:
    """What of f and the re-step an env (or its class) lacks, in words; None if nothing."""
    if missing_methods(env):
        return "back_step_action (f): BER stores no twins of it, so there is no K to measure"
    is_restep = issubclass(env, Restep) if isinstance(env, type) else isinstance(env, Restep)
    if not is_restep:
        return (
            "restep (ber_torchrl.envs.protocols.Restep): its twins cannot be re-stepped; "
            "see docs/reversibility.md"
        )
    return None


def refuse_unused(overrides: Sequence[str], used: Sequence[str], why: str) -> None:
    """``ConfigError`` naming the first override whose key is not one of ``used`` (or below
    one): a key the command would otherwise ignore, silently."""
    for override in overrides:
        key = OverridesParser.create().parse_override(override).key_or_group
        if not any(key == u or key.startswith(f"{u}.") for u in used):
            own = ", ".join([*used, *OWN_KEYS]).replace("policy", "policy=<run dir>")
            raise ConfigError(f"{key}: not read by this command{why}; it takes {own}")


def config_from_command_line(overrides: Sequence[str], config_dir: str | None = None) -> Config:
    """The typed config that ``overrides`` compose from ``conf/`` with ``algo=ber`` (whose
    ``algo.ber.cut_at_goal`` applies), ``config_dir``'s ``task/`` first where given, checked
    as ``train.py`` checks a run's, f and the re-step too, and for keys this command does not
    read; ``ConfigError`` in one line naming the key."""
    composed = with_config_dir(list(overrides), config_dir) if config_dir else list(overrides)
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        config = validate(compose_config("config", ["algo=ber", *composed]))
    refuse_unused(overrides, USED_KEYS, " (it measures K and trains nothing)")
    # train.py's checks of the env class for a replay without f: f's line is this tool's
    check_env_class(config.task, AlgoConfig(name="ddpg"))
    target = config.task.env_arguments()["_target_"]
    factory = env_factory(target)
    lacks = _lacks(factory) if isinstance(factory, type) else None
    if lacks:
        raise ConfigError(f"task.env._target_: {target} has no {lacks}")
    return config


def policy_config(run_dir: Path, overrides: Sequence[str]) -> Config:
    """The config of the finished run in ``run_dir`` on the CPU, as evaluation loads it, with
    the command line's :data:`POLICY_KEYS`; ``ConfigError`` in one line naming the key or
    the run's file."""
    refuse_unused(overrides, POLICY_KEYS, " with policy=<run dir>, whose config.yaml sets it")
    try:
        check_run_dir(run_dir)
    except RunError as error:
        raise ConfigError(f"policy: {error}") from None
    typed = OmegaConf.structured(load_run_config(run_dir, device="cpu"))
    for override in overrides:
        parsed = OverridesParser.create().parse_override(override)
        try:
            OmegaConf.update(typed, parsed.key_or_group, parsed.value())
        except OmegaConfBaseException as error:
            raise ConfigError(f"{parsed.key_or_group}: {str(error).splitlines()[0]}") from None
    return validate(typed)


def config_dir_option(argv: Sequence[str]) -> tuple[str | None, list[str]]:
    """``--config-dir DIR`` (``--config-dir=DIR``, ``-cd DIR``), as ``train.py`` takes it, and
    the other words; any other option is refused."""
    config_dir, rest, words = None, [], iter(argv)
    for word in words:
        flag, equals, value = word.partition("=")
        if flag in CONFIG_DIR_FLAGS:
            config_dir = value if equals else next(words, "")
            if not config_dir:
                raise ConfigError(f"{flag}: needs a directory, as in {flag} my_env/conf")
        elif word.startswith("-"):
            raise ConfigError(f"{flag}: not an option of this command (it takes --config-dir)")
        else:
            rest.append(word)
    return config_dir, rest


def own_keys(argv: Sequence[str]) -> tuple[dict[str, int | Path | None], list[str]]:
    """This command's keys (:data:`OWN_KEYS`) and the config's overrides, apart."""
    jobs(argv, multirun=False)  # every override parses, or one line naming it
    own, rest = dict(OWN_KEYS), []
    for override in argv:
        parsed = OverridesParser.create().parse_override(override)
        key, value, given = parsed.key_or_group, parsed.value(), override.partition("=")[2]
        if key not in OWN_KEYS:
            rest.append(override)
        elif key == "policy":
            if not isinstance(value, str) or not value:
                raise ConfigError(f"policy: must be a run directory, got {given!r}")
            own[key] = Path(value)
        elif not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ConfigError(f"{key}: must be an integer >= 1, got {given}")
        else:
            own[key] = value
    return own, rest


#: The twins' two constructions (``BackStep``'s ``time_reversal``), as the report names them.
REVERSALS = {False: "twins", True: "time-reversed twins"}


def report(
    task: str,
    episodes: str,
    max_steps: int,
    seed: int,
    k: dict[bool, dict[str, torch.Tensor]],
    own_error: dict[str, torch.Tensor],
) -> str:
    """What the command prints: the budget (``episodes``: how many, and whose), K's table by
    space (the twins' without and with time reversal, keyed by ``time_reversal``, then the
    forward transitions' own: the re-step's error), the verdicts and the re-step's error."""
    own = figures(own_error[GOAL_SPACE])
    return "\n".join(
        [
            f"K of Eq. 2 on task={task}: the twins of {episodes} episodes of up to {max_steps} "
            f"steps (seed {seed}), re-stepped by the env",
            "",
            *TABLE_HEAD,
            *(
                row(f"{space}, {REVERSALS[reversal]}", values)
                for reversal, spaces in k.items()
                for space, values in spaces.items()
            ),
            *(row(f"{space}, forward (re-step error)", v) for space, v in own_error.items()),
            "",
            *(f"verdict, {REVERSALS[r]}: {verdict(spaces[GOAL_SPACE])}" for r, spaces in k.items()),
            f"re-step error: median K {own.get('median', 0):.3f}, max {own.get('max', 0):.3f} on "
            "the forward transitions in goal space (0: exact; else a floor under the twins' K)",
        ]
    )


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if {"-h", "--help"} & set(argv):
        print(__doc__)
        return
    policy: TensorDictModuleBase | None = None
    try:
        config_dir, words = config_dir_option(argv)
        own, overrides = own_keys(words)
        episodes, run_dir = own["episodes"], own["policy"]
        if run_dir is None:
            config = config_from_command_line(overrides, config_dir)
        elif config_dir is not None:
            raise ConfigError(
                "--config-dir: not read with policy=<run dir>, whose config.yaml holds its task"
            )
        else:
            config = policy_config(run_dir, overrides)
            policy = load_controller(run_dir, snake_only=False).learner.policy
        torch.set_num_threads(config.threads)
        env = env_from_config(config.task, episodes, config.seed, config.device, evaluation=True)
        lacks = _lacks(env)  # an env that a factory function builds is checked once built
        if lacks:
            target = config.task.env_arguments()["_target_"]
            raise ConfigError(f"task.env._target_: {target} has no {lacks}")
    except ConfigError as error:
        fail(str(error))
    if policy is None:
        trajectory, acting = random_trials(env, config.seed), f"{episodes} random-action"
    else:
        trajectory, acting = greedy_trial(env, policy), f"{episodes} greedy ({run_dir}'s policy)"
    k = {}
    for reversal in REVERSALS:
        back_step = BackStep(env, cut_at_goal=config.algo.ber.cut_at_goal, time_reversal=reversal)
        try:
            k[reversal] = twin_k(env, back_step.back_step(trajectory))
        except ValueError as error:  # a re-step the env's arguments do not allow
            fail(str(error))
    own_error = twin_k(env, valid_transitions(trajectory))
    print(report(config.task.name, acting, env.max_steps, config.seed, k, own_error))


if __name__ == "__main__":
    main()
