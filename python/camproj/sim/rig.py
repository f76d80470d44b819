"""The simulated rig: a world and its devices, with ground truth kept apart.

>>> rig = SimRig(load_scene("examples/scenes/two-things.json"))   # doctest: +SKIP
>>> frame = rig.kinect.capture()        # what perception may use
>>> rig.truth.objects()                 # what only evaluators may use
"""

from __future__ import annotations

from camproj.rig.protocols import Installation
from camproj.sim.devices import SimArm, SimGripper, SimKinect, SimProjector, SimWristCamera
from camproj.sim.person import SimSafetySensor
from camproj.sim.rig_config import RigConfig
from camproj.sim.scene import Scene
from camproj.sim.truth import SimTruth
from camproj.sim.world import PHYSICS_HZ, SimWorld


class SimRig:
    """Kinect, projector, wrist camera, arm and gripper on one simulated table: an
    implementation of :class:`camproj.rig.protocols.Rig` (``truth`` is extra, for
    :mod:`camproj.eval`; domain code never reads it).

    ``sensor_seed`` seeds the sensors' noise (defaults to the scene's seed);
    ``sensors`` (``"realistic"`` or ``"ideal"``) overrides the scene's sensor mode
    (:mod:`camproj.sim.sensors`; default realistic).
    """

    def __init__(
        self,
        scene: Scene,
        rig: RigConfig | None = None,
        renderer: str | None = None,
        sensor_seed: int | None = None,
        sensors: str | None = None,
    ) -> None:
        self._sensors = sensors
        cfg = (rig if rig is not None else scene.rig_config()).with_sensors(sensors)
        self.world = SimWorld(scene, cfg, renderer)
        self.projector = SimProjector(self.world)
        seed = scene.seed if sensor_seed is None else sensor_seed
        self.kinect = SimKinect(self.world, self.projector, sensor_seed=seed)
        self.wrist = SimWristCamera(self.world, self.projector, sensor_seed=seed)
        self.arm = SimArm(self.world, sensor_seed=seed)
        self.gripper = SimGripper(self.arm)
        self.safety = SimSafetySensor(self.world, sensor_seed=seed)  # sees no one until a fault
        cfg = self.world.rig
        self.installation = Installation(
            handover_a_m=tuple(cfg.handover_table),  # the arm's frame is the table frame
            person_radius_m=cfg.person_radius_m,
            workspace_x_m=cfg.workspace_x_m,
            workspace_y_m=cfg.workspace_y_m,
        )
        self.truth = SimTruth(self.world)

    def wait(self, duration_s: float) -> None:
        """Step the physics for ``duration_s`` seconds (the controllers hold)."""
        self.world.step(max(1, int(round(duration_s * PHYSICS_HZ))))

    def replace_scene(self, scene: Scene, sensor_seed: int | None = None) -> None:
        """Put another scene on the same rig (same devices, new objects and lighting)."""
        self.world.replace_scene(scene, scene.rig_config().with_sensors(self._sensors))
        self.projector.blank()
        seed = scene.seed if sensor_seed is None else sensor_seed
        for device in (self.kinect, self.wrist, self.arm):
            device.sensor_seed = seed
        self.kinect.frames_taken = self.wrist.frames_taken = self.arm._reads = 0
        self.kinect.fault = self.wrist.fault = self.arm.fault = self.safety.person = None
        self.safety.sensor_seed = seed

    @property
    def sensors(self) -> str:
        """The sensor mode this rig runs in: ``"realistic"`` or ``"ideal"``."""
        return self.world.rig.sensors

    @property
    def renderer_name(self) -> str:
        return self.world.renderer.name

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> SimRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
