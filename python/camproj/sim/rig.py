"""The simulated rig: a world and its devices, with ground truth kept apart.

>>> rig = SimRig(load_scene("examples/scenes/two-things.json"))   # doctest: +SKIP
>>> frame = rig.kinect.capture()        # what perception may use
>>> rig.truth.objects()                 # what only evaluators may use
"""

from __future__ import annotations

from camproj.sim.devices import SimArm, SimKinect, SimProjector, SimWristCamera
from camproj.sim.rig_config import RigConfig
from camproj.sim.scene import Scene
from camproj.sim.truth import SimTruth
from camproj.sim.world import SimWorld


class SimRig:
    """Kinect, projector, wrist camera and arm on one simulated table.

    ``sensor_seed`` seeds the sensors' noise (defaults to the scene's seed).
    """

    def __init__(
        self,
        scene: Scene,
        rig: RigConfig | None = None,
        renderer: str | None = None,
        sensor_seed: int | None = None,
    ) -> None:
        self.world = SimWorld(scene, rig, renderer)
        self.projector = SimProjector(self.world)
        seed = scene.seed if sensor_seed is None else sensor_seed
        self.kinect = SimKinect(self.world, self.projector, sensor_seed=seed)
        self.wrist = SimWristCamera(self.world, self.projector)
        self.arm = SimArm(self.world)
        self.truth = SimTruth(self.world)

    def replace_scene(self, scene: Scene, sensor_seed: int | None = None) -> None:
        """Put another scene on the same rig (same devices, new objects and lighting)."""
        self.world.replace_scene(scene)
        self.projector.blank()
        self.kinect.sensor_seed = scene.seed if sensor_seed is None else sensor_seed
        self.kinect.frames_taken = 0

    @property
    def renderer_name(self) -> str:
        return self.world.renderer.name

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> SimRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
