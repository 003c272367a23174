"""`binpick calibrate`: a scene camera's checkerboard and hand-eye calibration (controllers.calibration)."""

from __future__ import annotations

from binpick.experiments.cli_options import Number, add_scene, add_seed, scene_config_of
from binpick.sim.calibration_board import MAX_VIEWS, MIN_VIEWS

NAME = "calibrate"
HELP = "calibrate a scene's camera (checkerboard + hand-eye) and print the residual"


def add_arguments(p) -> None:
    add_scene(p)
    add_seed(p, "scene seed")
    p.add_argument("--views", type=Number(MIN_VIEWS, MAX_VIEWS), default=20, help="board views")


def run(args) -> int:
    from binpick.controllers.calibration import calibrate
    from binpick.controllers.start_pose import make_scene

    scene = make_scene(scene_config_of(args))
    try:
        result = calibrate(scene, args.seed, views=args.views)
    finally:
        scene.close()
    print(f"{args.scene} {scene.camera} camera, seed {args.seed}: {result.views} views, reprojection "
          f"{result.reprojection_px:.3f} px, pose error {result.position_error_mm:.2f} mm / "
          f"{result.rotation_error_deg:.3f} deg, fx {result.K[0, 0]:.1f} px")
    return 0
