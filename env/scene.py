"""SAPIEN 3 scene that renders a `BatchedActiveTrack` state: table, ECM arm, camera, cubes.

The scene holds no dynamics of its own: every render copies the joint values, the cube's
position and the distractors' poses from the array state into kinematic SAPIEN actors.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from env import geometry as geo
from env.task import TaskConfig

TARGET_RGB = (230, 25, 75)
DISTRACTOR_RGB = (
    (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 190),
)  # fmt: skip
SHAFT_LENGTH = 0.38
HIDDEN = np.array([0.0, 0.0, -5.0])


def _pose(position: np.ndarray, rotation: np.ndarray | None = None):
    import sapien

    if rotation is None:
        return sapien.Pose(np.asarray(position, dtype=np.float32))
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return sapien.Pose(np.asarray(position, dtype=np.float32), np.array([w, x, y, z], np.float32))


def _material(rgb: tuple[int, int, int], roughness: float = 0.6):
    import sapien

    color = [c / 255.0 for c in rgb] + [1.0]
    return sapien.render.RenderMaterial(base_color=color, roughness=roughness, specular=0.1)


def sapien_camera_rotation(rotation: np.ndarray) -> np.ndarray:
    """SAPIEN cameras look along +x with +z up; map our (right, up, back) columns to that."""
    right, up, back = rotation[:, 0], rotation[:, 1], rotation[:, 2]
    return np.stack([-back, -right, up], 1)


class SceneRenderer:
    """Renders the endoscope view, its segmentation, and a third-person view."""

    def __init__(self, task: TaskConfig, image_size: int = 256) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import sapien

            self.scene = sapien.Scene()
        self.task = task
        self.image_size = image_size
        scene = self.scene
        scene.set_ambient_light([0.45, 0.45, 0.45])
        scene.add_directional_light([-0.4, 0.3, -1.0], [0.9, 0.9, 0.9], shadow=False)
        scene.add_point_light([0.3, 0.0, 1.2], [0.6, 0.6, 0.6])
        self._build_table()
        self.target = self._box("target", task.cube_side / 2, TARGET_RGB)
        self.distractors = [
            self._box(f"distractor_{i}", task.cube_side / 2, DISTRACTOR_RGB[(i // 2) % 9])
            for i in range(task.n_distractors)
        ]
        self.arm = self._build_arm()
        self.endoscope = scene.add_camera(
            "endoscope", image_size, image_size, geo.FOV_Y, 0.01, 10.0
        )
        self.outside = scene.add_camera("outside", 640, 480, np.deg2rad(45.0), 0.05, 20.0)
        self._outside_size = (640, 480)
        self._layout_seed: int | None = None

    # --- building ------------------------------------------------------------------------
    def _build_table(self) -> None:
        builder = self.scene.create_actor_builder()
        builder.add_box_visual(half_size=[1.2, 1.0, 0.005], material=_material((205, 200, 190)))
        builder.build_static(name="table").set_pose(_pose([0.05, 0.0, -0.005]))
        tile = _material((170, 165, 155))
        builder = self.scene.create_actor_builder()
        for i in range(-6, 7):
            builder.add_box_visual(
                _pose([0.1 * i, 0.0, 0.0]), half_size=[0.002, 1.0, 0.0005], material=tile
            )
            builder.add_box_visual(
                _pose([0.05, 0.1 * i, 0.0]), half_size=[1.2, 0.002, 0.0005], material=tile
            )
        builder.build_static(name="grid").set_pose(_pose([0.0, 0.0, 0.0005]))

    def _box(self, name: str, half: float, rgb: tuple[int, int, int]):
        builder = self.scene.create_actor_builder()
        builder.add_box_visual(half_size=[half] * 3, material=_material(rgb, 0.5))
        actor = builder.build_kinematic(name=name)
        actor.set_pose(_pose(HIDDEN))
        return actor

    def _build_arm(self) -> dict:
        grey, dark = _material((150, 155, 165), 0.4), _material((60, 62, 70), 0.3)
        arm = {}
        builder = self.scene.create_actor_builder()
        # A fixed mount from the SurRoL base position to the yaw axis above the RCM.
        builder.add_box_visual(half_size=[0.06, 0.06, 0.06], material=grey)
        builder.build_static(name="ecm_base").set_pose(_pose([-0.05, 0.0, 1.0024]))
        for name, half, mat in (
            ("ecm_yaw", [0.03, 0.03, 0.12], grey),
            ("ecm_pitch", [0.02, 0.02, 0.16], grey),
        ):
            builder = self.scene.create_actor_builder()
            builder.add_box_visual(half_size=half, material=mat)
            arm[name] = builder.build_kinematic(name=name)
        builder = self.scene.create_actor_builder()
        builder.add_cylinder_visual(radius=0.006, half_length=SHAFT_LENGTH / 2, material=dark)
        arm["ecm_shaft"] = builder.build_kinematic(name="ecm_shaft")
        builder = self.scene.create_actor_builder()
        builder.add_box_visual(half_size=[0.012, 0.014, 0.004], material=grey)
        arm["ecm_roll"] = builder.build_kinematic(name="ecm_roll")
        return arm

    # --- state sync ----------------------------------------------------------------------
    def sync(self, sim, index: int) -> None:
        """Copy episode `index` of a `BatchedActiveTrack` into the scene."""
        seed = int(sim.seeds[index])
        if seed != self._layout_seed:
            placed = sim.distractors[index]
            for i, actor in enumerate(self.distractors):
                if i < len(placed):
                    x, y, yaw = placed[i]
                    rot = Rotation.from_euler("z", yaw).as_matrix()
                    actor.set_pose(_pose([x, y, self.task.cube_side / 2], rot))
                else:
                    actor.set_pose(_pose(HIDDEN))
            self._layout_seed = seed
        self.target.set_pose(_pose(sim.cube_position()[index]))
        joints = sim.joints[index : index + 1]
        rotation = geo.camera_rotation(joints)[0]
        eye = geo.eye_position(joints, rotation[None, :, 2])[0]
        forward = -rotation[:, 2]
        pointing = geo.camera_rotation(joints * np.array([1.0, 1.0, 1.0, 0.0]))[0]
        yaw_only = geo.camera_rotation(joints * np.array([1.0, 0.0, 1.0, 0.0]))[0]
        rcm = geo.RCM_POSITION
        # Yaw link: a column above the RCM turning with yaw; pitch link: a beam along the shaft.
        self.arm["ecm_yaw"].set_pose(_pose(rcm + np.array([0.0, 0.0, 0.16]), yaw_only))
        self.arm["ecm_pitch"].set_pose(_pose(rcm + 0.12 * pointing[:, 1] - 0.2 * forward, pointing))
        shaft_axis = np.stack([forward, pointing[:, 1], np.cross(forward, pointing[:, 1])], 1)
        centre = eye - forward * (SHAFT_LENGTH / 2 + 0.004)
        self.arm["ecm_shaft"].set_pose(_pose(centre, shaft_axis))
        self.arm["ecm_roll"].set_pose(_pose(eye - 0.03 * forward + 0.01 * rotation[:, 1], rotation))
        self.endoscope.entity.set_pose(_pose(eye, sapien_camera_rotation(rotation)))

    # --- pictures ------------------------------------------------------------------------
    def _shoot(self, camera) -> None:
        self.scene.update_render()
        camera.take_picture()

    def endoscope_rgb(self, sim, index: int = 0) -> np.ndarray:
        """Endoscope view [S, S, 3] uint8."""
        self.sync(sim, index)
        self._shoot(self.endoscope)
        rgba = self.endoscope.get_picture("Color")
        return (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)

    def endoscope_target_mask(self, sim, index: int = 0) -> np.ndarray:
        """Boolean [S, S] mask of the target cube's pixels in the endoscope view."""
        self.sync(sim, index)
        self._shoot(self.endoscope)
        seg = self.endoscope.get_picture("Segmentation")
        return seg[..., 1] == self.target.per_scene_id

    def third_person_rgb(self, sim, index: int = 0, width: int = 640, height: int = 480):
        """A fixed outside view of the scene [H, W, 3] uint8."""
        if (width, height) != self._outside_size:
            self.scene.remove_camera(self.outside)
            self.outside = self.scene.add_camera(
                "outside", width, height, np.deg2rad(45.0), 0.05, 20.0
            )
            self._outside_size = (width, height)
        self.sync(sim, index)
        eye, look = np.array([1.55, -1.1, 1.45]), np.array([0.15, 0.0, 0.25])
        forward = (look - eye) / np.linalg.norm(look - eye)
        left = np.cross([0.0, 0.0, 1.0], forward)
        left /= np.linalg.norm(left)
        rot = np.stack([forward, left, np.cross(forward, left)], 1)
        self.outside.entity.set_pose(_pose(eye, rot))
        self._shoot(self.outside)
        rgba = self.outside.get_picture("Color")
        return (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)
