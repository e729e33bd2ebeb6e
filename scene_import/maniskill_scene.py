"""A ManiSkill ``SceneBuilder`` for scene bundles, so that any ManiSkill task can load our homes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sapien
from mani_skill.utils.scene_builder import SceneBuilder

from .bundle import SceneBundle
from .sapien_scene import add_lighting


class BundleSceneBuilder(SceneBuilder):
    """Builds a bundle's mesh as one static actor (visual + nonconvex collision) in every parallel scene."""

    builds_lighting = True

    def __init__(self, env, bundle: SceneBundle, robot_init_qpos_noise: float = 0.0, collision: bool = True) -> None:
        super().__init__(env, robot_init_qpos_noise=robot_init_qpos_noise)
        self.bundle = bundle
        self.collision = collision  # tasks that move kinematically on the navmap can skip collision cooking
        nav = bundle.navmap
        self.navigable_positions = [nav.cell_to_world(np.argwhere(nav.islands == nav.largest_island))]

    def build(self, build_config_idxs: list[int] | None = None) -> None:
        mesh = str(Path(self.bundle.mesh_path))
        builder = self.scene.create_actor_builder()
        builder.add_visual_from_file(mesh)
        if self.collision:
            builder.add_nonconvex_collision_from_file(mesh)
        builder.initial_pose = sapien.Pose()
        self.home = builder.build_static(name=f"scene-{self.bundle.name}")
        self.scene_objects = {"home": self.home}
        self.movable_objects = {}
        self.articulations = {}
        add_lighting(self.scene)

    def initialize(self, env_idx, init_config_idxs: list[int] | None = None) -> None:
        """The home is static: nothing to reset."""
