"""The benchmark suites of ``python -m benchmarks``: which scripts, with which arguments.

A suite is one or more :class:`Step` s, each one process running an existing benchmark
script (``python -m benchmarks.<module> ... --out FILE``) that rewrites its JSON after every
finished row. Steps of one suite write the same file (the on-policy suite runs our trainers
and brax's PPO in separate processes, the second appending), so a step killed at its time
limit loses only its unfinished row. ``args`` is the full-size call, sized so that a suite's
steps together fit a 10-minute device call (``timeout_s`` each); ``quick`` is a CPU smoke
size (``None``: the suite has no CPU-sized call).
"""

from __future__ import annotations

import dataclasses


def argv(line: str) -> tuple[str, ...]:
    """The arguments of a command line (words without spaces of their own)."""
    return tuple(line.split())


#: Seconds one device call may run; every suite's full-size steps fit inside it.
DEVICE_BUDGET_S = 600


@dataclasses.dataclass(frozen=True, kw_only=True)
class Step:
    """One process of a suite."""

    module: str  # benchmarks.<module>
    args: tuple[str, ...]  # full-size arguments (without --out)
    quick: tuple[str, ...] | None  # CPU smoke arguments, None = none
    timeout_s: int  # limit of the full-size process on one GPU (rows finished so far stay)
    gpu_lock: bool = False  # the script takes --gpu-lock FILE
    env: tuple[tuple[str, str], ...] = ()  # environment variables of its process (XLA_FLAGS)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Suite:
    """A named group of steps writing one JSON file."""

    name: str
    description: str  # one line: what is timed, against which peer
    steps: tuple[Step, ...] = ()
    peer: str | None = None  # what our numbers are divided by
    built: bool = True  # False: registered, but no script measures it yet
    heavy_quick: bool = False  # its quick run compiles big programs (MJX, a CNN trainer:
    # minutes on 2 CPU cores)

    def __post_init__(self) -> None:
        total = sum(s.timeout_s for s in self.steps)
        if total > DEVICE_BUDGET_S - 30:
            raise ValueError(f"suite {self.name!r}: steps take {total} s, over the budget")


_FAST_MJX = ("halfcheetah-safe-fast", "ant-safe-fast")
_MJX_NAMES = (*_FAST_MJX, "halfcheetah-safe", "ant-safe")
# a small SAC run of `lyajax train` (the plumbing of mjx-train on a classic env, CPU)
_TINY_SETS = tuple(
    x
    for s in ("hidden=16,16", "eval_every=500", "warmup_steps=200", "eval_episodes=2",
              "grad_steps_per_iter=4", "batch_size=32", "env.max_steps=50")
    for x in ("--set", s)
)  # fmt: skip

#: The XLA settings the ``offpolicy-xla`` suite compares, the default first (its peer): GPU
#: command buffers (CUDA graphs) off; on with while loops and conditionals captured too (the
#: trainer is one long ``lax.scan``, whose body is launched kernel by kernel otherwise); the
#: default once more last.
XLA_VARIANTS = (
    "",
    "--xla_gpu_enable_command_buffer=",
    "--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL",
    "--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL"
    " --xla_gpu_graph_min_graph_size=1",
    "",  # the default again: the spread between two timings of the same program
)

SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite(
            name="envs",
            description="classic-env steps/s (vmapped env_step with auto-reset) by number of envs",
            steps=(
                Step(
                    module="envs",
                    args=("--envs", "all", "--batch", "1,1024,65536"),
                    quick=argv("--envs cartpole-cost --batch 1,8 --steps 5 --repeats 1"),
                    timeout_s=170,
                ),
            ),
        ),
        Suite(
            name="mjx",
            description="MJX task steps/s vs the raw mjx.step rate and brax's MJX envs",
            peer="raw mjx.step of the same model; brax's env code on our model",
            steps=(
                Step(
                    module="mjx_envs",
                    args=(
                        "--envs",
                        *_FAST_MJX,
                        *argv("--batches 4096 --steps 50 --repeats 2"),
                        *argv("--brax-matched-batches --brax-own-batches"),
                    ),
                    quick=("--tiny", "--envs", "halfcheetah-safe-fast"),
                    timeout_s=540,
                    gpu_lock=True,
                ),
            ),  # fmt: skip
            heavy_quick=True,
        ),
        Suite(
            name="mjx-stability",
            description="diverged / non-finite env steps per ten million random-action MJX steps",
            steps=(
                Step(
                    module="mjx_stability",
                    args=("--names", *_MJX_NAMES, "--max-seconds", "25"),
                    quick=("--tiny",),
                    timeout_s=480,
                ),
            ),
            heavy_quick=True,
        ),
        Suite(
            name="offpolicy",
            description="LAC / SAC training on cartpole-cost by number of vmapped seeds",
            peer="Stable-Baselines3 SAC (one CPU process)",
            steps=(
                Step(
                    module="offpolicy",
                    args=("--seeds", "1,4,16,64", "--steps", "20000"),
                    quick=("--tiny", "--algos", "sac", "--no-sb3"),
                    timeout_s=360,
                ),
            ),
        ),
        Suite(
            name="offpolicy-xla",
            description="LAC training on cartpole-cost at ten vmapped seeds under XLA's GPU "
            "command-buffer settings",
            peer="the same program at the default XLA flags, in the same job",
            steps=tuple(
                Step(
                    module="offpolicy",
                    args=argv("--append --algos lac --seeds 10 --steps 40000 --no-sb3 --repeats 3"),
                    quick=argv("--append --tiny --algos lac --no-sb3"),
                    timeout_s=110,
                    env=(("XLA_FLAGS", flags),) if flags else (),
                )
                for flags in XLA_VARIANTS
            ),
        ),
        Suite(
            name="onpolicy",
            description="PPO / LPPO training on brax's MJX ant at brax's published config",
            peer="brax PPO (its own process)",
            steps=(
                Step(
                    module="onpolicy",
                    args=argv("--append --peer skip --algos ppo,lppo --seeds 1,16 --steps 2000000"),
                    quick=("--tiny", "--algos", "ppo", "--peer", "skip"),
                    timeout_s=380,
                ),
                Step(
                    module="onpolicy",
                    args=("--append", "--peer", "only", "--steps", "2000000"),
                    quick=None,
                    timeout_s=170,
                ),
            ),  # fmt: skip
        ),
        Suite(
            name="mjx-train",
            description="lyajax train on the MJX tasks, ten seeds, vs SB3 on gymnasium MuJoCo",
            peer="Stable-Baselines3 SAC / PPO on HalfCheetah-v5 (its own CPU process)",
            steps=(
                Step(
                    module="mjx_train",
                    args=argv(
                        "--rows ppo:halfcheetah-safe lppo:ant-safe --seeds 10 --steps 1000000"
                    ),
                    quick=(*argv("--rows sac:cartpole-cost --seeds 2 --steps 1000"), *_TINY_SETS),
                    timeout_s=400,
                ),
                Step(
                    module="mjx_train",
                    args=("--rows", "--peer", "sb3", "--sb3-steps", "5000", "--append"),
                    quick=None,
                    timeout_s=150,
                ),
            ),  # fmt: skip
        ),
        Suite(
            name="pong-env",
            description="pong-safe env steps/s (pixels rendered in JAX) by number of envs",
            peer="ale-py's AtariVectorEnv (the emulator, same preprocessing) on the CPU cores",
            steps=(
                Step(
                    module="pong_env",
                    args=argv("--batch 1,1024,8192 --steps 100 --repeats 5 --ale-batch 1,64"),
                    quick=argv("--batch 2 --steps 4 --repeats 1 --ale-batch 1 --ale-steps 20"),
                    timeout_s=300,
                ),
            ),
        ),
        Suite(
            name="pong-train",
            description="PPO / LPPO training on pong-safe end to end (collect and learn) by envs",
            steps=(
                Step(
                    module="pong_train",
                    args=argv("--algo ppo,lppo --envs 8,64,256 --iters 10 --repeats 3"),
                    quick=argv("--algo ppo --envs 2 --unroll 8 --iters 1 --repeats 1"),
                    timeout_s=540,
                ),
            ),
            heavy_quick=True,
        ),
        Suite(
            name="scaling",
            description="seeds/s and env-steps/s from one device to all (sharded seeds / envs)",
            steps=(
                Step(
                    module="scaling",
                    args=("--devices", "all"),
                    quick=argv("--tiny --algos lac --layouts seeds --devices 1 --repeats 1"),
                    timeout_s=540,
                ),
            ),
        ),
        Suite(
            name="compile",
            description="trace / lower / XLA-compile seconds of one trainer program",
            steps=(
                Step(
                    module="compile_time",
                    args=("--env", "brax:ant", "--cache"),
                    quick=("--env", "point-circle", "--num-envs", "8", "--modes", "per_step"),
                    timeout_s=300,
                ),
            ),
        ),
    )
}


def get(name: str) -> Suite:
    """The suite called ``name``, else ``ValueError`` naming the known ones."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known: {', '.join(SUITES)}")
    return SUITES[name]
