"""Perception: a twin VAE (RGB and depth) pre-trained per scene on 36-view sweeps at random points.

Public face::

    from agents.perception import TwinEncoder, vae_path, make_config, collect, train_vae
    enc = TwinEncoder.load(vae_path(bundle, "cpu"))
    z_rgb, z_depth = enc.encode(rgb_uint8_nhw3, depth_m_nhw1)  # (N, Nz) each, sampled z or mu
"""

from .checkpoint import load_model, read_vae_checkpoint, read_vae_info, save_checkpoint, vae_path
from .config import VAE_PRESETS, VAEConfig, make_config
from .dataset import ViewSet, collect, concat_views, dataset_dir, load_views
from .encoder import TwinEncoder
from .errors import CheckpointError, DatasetError, PerceptionError, TrainingError
from .model import ConvVAE, TwinVAE
from .train import TrainResult, train_vae, train_vae_on_homes

__all__ = [
    "VAE_PRESETS",
    "CheckpointError",
    "ConvVAE",
    "DatasetError",
    "PerceptionError",
    "TrainResult",
    "TrainingError",
    "TwinEncoder",
    "TwinVAE",
    "VAEConfig",
    "ViewSet",
    "collect",
    "concat_views",
    "dataset_dir",
    "load_model",
    "load_views",
    "make_config",
    "read_vae_checkpoint",
    "read_vae_info",
    "save_checkpoint",
    "train_vae",
    "train_vae_on_homes",
    "vae_path",
]
