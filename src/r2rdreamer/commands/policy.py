"""``r2rdreamer policy train`` (lerobot's Diffusion Policy or pi0 on one of our datasets) and
``r2rdreamer policy eval`` (closed-loop rollouts on a sim task's held-out configurations)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.metadata import load_structured_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("policy", help="train a policy on a dataset and evaluate it in the simulator")
    psub = p.add_subparsers(dest="policy_command", required=True, parser_class=type(p))
    t = psub.add_parser("train", help="train lerobot's Diffusion Policy or pi0 on a LeRobot dataset")
    t.add_argument("dataset", type=Path)
    t.add_argument("--out", type=Path, required=True, help="the run folder; a killed training resumes from its last "
                   "checkpoint (every save_every steps) when the same command is run again")
    t.add_argument("--config", type=Path, default=None, help="YAML/JSON PolicyTrainConfig")
    t.add_argument("--preset", default=None, help="cpu (default), standard (Diffusion Policy on a GPU) or pi0")
    t.add_argument("--pretrained", default=None, help="a local lerobot checkpoint folder to start from "
                                                       "(pi0: e.g. a copy of lerobot/pi0_base)")
    t.add_argument("--tokenizer", default=None, help="pi0: a local folder with PaliGemma's tokenizer")
    t.add_argument("--steps", type=int, default=None)
    t.add_argument("--minutes", type=float, default=None)
    t.add_argument("--seed", type=int, default=None)
    t.add_argument("--val", type=Path, default=None, help="a LeRobot dataset of held-out demos of the same task "
                   "(Diffusion Policy): its denoising loss is logged every save_every steps (run.json's validation)")
    t.add_argument("--patience", type=int, default=None, help="with --val: stop once this many held-out scores in a "
                   "row have not lowered the lowest (0: the whole schedule)")
    t.add_argument("--keep-best", action="store_true", default=None, help="with --val: save the weights that "
                   "scored the lowest held-out loss instead of the last")
    t.set_defaults(handler=run_train)
    e = psub.add_parser("eval", help="roll a trained policy out on a sim task's 32 held-out configurations")
    e.add_argument("run", type=Path)
    e.add_argument("--task", default=None, help="default: the task the training data came from")
    e.add_argument("--trials", type=int, default=None, help="the first N held-out configurations (default: all 32)")
    e.add_argument("--max-steps", type=int, default=None, help="control steps per trial (default: 1.5 x the "
                                                                 "longest training episode)")
    e.add_argument("--at-source", action="store_true", help="roll out from the first training episode's own "
                   "configuration instead (10 seeded trials unless --trials): the memorisation check")
    e.add_argument("--videos", type=int, default=2)
    e.add_argument("--seed", type=int, default=0, help="trial i draws the policy's noise from seed + i")
    e.add_argument("--out", type=Path, default=None, help="folder for eval.json and rollout videos (default RUN/eval)")
    e.add_argument("--workers", type=int, default=1, help="processes that split the trials (one thread each; the "
                   "report is the same for any number)")
    e.add_argument("--batch", type=int, default=1, help="trials stepped in lockstep that ask the policy together "
                   "(several times faster per trial for a Diffusion Policy on a CPU; the report depends on the "
                   "seed and --batch, never on --workers)")
    e.add_argument("--sampler", default=None, help="Diffusion Policy's denoising sampler for this evaluation, KIND:STEPS "
                   "(DDPM or DDIM, e.g. DDIM:10; default: the one it was trained with)")
    e.set_defaults(handler=run_eval)


def run_train(args: argparse.Namespace) -> int:
    from r2rdreamer.policy.config import PolicyTrainConfig
    from r2rdreamer.policy.train import train_policy

    data = load_structured_file(args.config) if args.config else {}
    for key in ("preset", "steps", "minutes", "seed", "pretrained", "tokenizer", "patience", "keep_best"):
        if getattr(args, key) is not None:
            data[key] = getattr(args, key)
    try:
        config = from_mapping(PolicyTrainConfig, data, "")
    except ValueError as err:
        raise InputError(str(err), str(args.config or "policy train")) from None
    run = train_policy(args.dataset, args.out, config, validation=args.val)
    print(f"trained {json.loads((run / 'run.json').read_text())['policy']} ({config.preset}) -> {run}")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    from r2rdreamer.policy.rollout import evaluate
    from r2rdreamer.policy.sampler import parse_sampler

    if args.trials is not None and not 1 <= args.trials <= 32:
        raise InputError("must be in 1..32 (the task's held-out configurations)", "--trials")
    sampler = parse_sampler(args.sampler) if args.sampler is not None else None
    out = args.out or args.run / ("eval_source" if args.at_source else "eval")
    report = evaluate(args.run, args.task, args.trials, args.videos, out, args.max_steps, args.seed, args.at_source,
                      args.workers, sampler, args.batch)
    print(json.dumps({k: report[k] for k in ("task", "trials", "successes", "success_rate", "first_grasp")}))
    return 0
