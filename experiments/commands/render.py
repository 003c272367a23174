"""`binpick render`: PNGs of one seeded scene (experiments.pictures)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import add_scene, add_seed, out_path, scene_config_of

NAME = "render"
HELP = "write PNGs of one seeded scene: labelled RGB, depth, segmentation, view"


def add_arguments(p) -> None:
    add_scene(p)
    add_seed(p, "scene seed")
    out_path(p, "folder for the PNGs", default=Path("docs"))


def run(args) -> int:
    from binpick.controllers.start_pose import make_scene
    from binpick.experiments.pictures import contact_sheet, depth_image, observe_labelled, segmentation_image, write_png
    from binpick.sim.spec_build import VIEW_CAMERA

    config = scene_config_of(args)
    args.out.mkdir(parents=True, exist_ok=True)
    scene = make_scene(config)
    try:
        scene.reset(args.seed)
        frame, labelled = observe_labelled(scene)
        images = [labelled, depth_image(frame.depth), segmentation_image(frame.seg), scene.renderer.rgb(VIEW_CAMERA)]
    finally:
        scene.close()
    titles = [f"{args.scene} seed {args.seed}: RGB, boxes, oracle grasp", "depth (near = bright)",
              "instance segmentation", "view camera"]
    for name, img in zip(["rgb", "depth", "seg", "view"], images, strict=True):
        write_png(args.out / f"{args.scene}_{name}.png", img)
    write_png(args.out / f"{args.scene}_sheet.png", contact_sheet(images, titles))
    print(f"wrote {args.out}/{args.scene}_{{rgb,depth,seg,view,sheet}}.png")
    return 0
