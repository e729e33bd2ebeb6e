"""``benchmark vae collect|train``: a scene's view dataset and its twin VAE."""

from __future__ import annotations

import argparse

from agents.perception import VAE_PRESETS, collect, make_config, train_vae
from astarnav_core.paths import existing_file
from benchmark.validate import new_output_file
from scene_import.bundle import SceneBundle

from .options import action_parser, add_verb


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    vae = add_verb(sub, common, "vae", "collect views and train the twin VAE of a scene", None)
    verbs = vae.add_subparsers(dest="vae_verb", metavar="ACTION", required=True)
    late = action_parser()  # --data-root after the action too (`vae --data-root X train` keeps X)

    def scene_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--scene", required=True, help="scene bundle name (see `benchmark scenes list`)")
        p.add_argument(
            "--preset",
            choices=sorted(VAE_PRESETS),
            default="cpu",
            help="cpu: 64x64, small encoder (default); paper: 192x192, 64->512 channels",
        )
        p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")

    c = verbs.add_parser("collect", parents=[late], help="render 36 views at random navigable points")
    scene_args(c)
    c.add_argument(
        "--points",
        type=int,
        default=None,
        help=f"points to render (default: cpu {VAE_PRESETS['cpu']['points']}, paper {VAE_PRESETS['paper']['points']})",
    )
    c.add_argument("--overwrite", action="store_true", help="discard an existing dataset and start again")
    c.set_defaults(func=run_collect)

    t = verbs.add_parser("train", parents=[late], help="train the RGB and depth VAEs on the scene's views")
    scene_args(t)
    t.add_argument("--iterations", type=int, default=None, help="override the preset's iteration count")
    t.add_argument(
        "--init",
        default=None,
        metavar="CKPT",
        help="fine-tune from this checkpoint (e.g. another scene's, for transfer)",
    )
    t.add_argument(
        "--out", default=None, metavar="PATH", type=new_output_file, help="checkpoint (default: in the scene folder)"
    )
    t.add_argument("--nz", type=int, choices=(128, 256), default=None, help="latent size (default 128)")
    t.add_argument("--use-mu", action="store_true", help="encoders return mu instead of sampled z by default")
    t.set_defaults(func=run_train)


def run_collect(args: argparse.Namespace) -> int:
    bundle = SceneBundle.load(args.scene, data_root=args.data_root)
    cfg = make_config(args.preset)
    folder = collect(bundle, cfg.width, args.points or cfg.points, seed=args.seed, overwrite=args.overwrite)
    print(f"views of {bundle.name} at {cfg.width}px: {folder}")
    return 0


def run_train(args: argparse.Namespace) -> int:
    bundle = SceneBundle.load(args.scene, data_root=args.data_root)
    cfg = make_config(
        args.preset, iterations=args.iterations, nz=args.nz, seed=args.seed, use_mu=True if args.use_mu else None
    )
    init = existing_file(args.init, "--init checkpoint") if args.init else None
    result = train_vae(bundle, cfg, out=args.out, init=init)
    h = result.held_out
    print(f"checkpoint: {result.checkpoint}\nreconstructions: {result.grid}\nTensorBoard: {result.log_dir}")
    print(
        f"held-out MSE per pixel: RGB {h['rgb_mse']:.4f} (mean image {h['rgb_mean_image_mse']:.4f}), "
        f"depth {h['depth_mse']:.4f} (mean image {h['depth_mean_image_mse']:.4f}); {result.seconds:.0f} s"
    )
    return 0
