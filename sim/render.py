"""Offscreen RGB / depth / instance-segmentation rendering of a Scene (EGL on headless machines)."""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.camera import Frame, camera_pose_from_mujoco, intrinsics_from_fovy, project
from binpick.sim.errors import BinpickError
from binpick.sim.sensor import apply_sensor
from binpick.sim.spec_build import OCCLUDER_GROUP
from binpick.sim.timing import timed

_FAR = 1e6
_OBJ_GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)
_OBJ_FLEX = int(mujoco.mjtObj.mjOBJ_FLEX)
_SEGMENT, _IDCOLOR = int(mujoco.mjtRndFlag.mjRND_SEGMENT), int(mujoco.mjtRndFlag.mjRND_IDCOLOR)
SHINY_SPECULAR = 0.7  # parts of materials this specular lose depth pixels (sensor.specular_dropout)


class SceneRenderer:
    """Renders the scene's cameras at the config's image size.

    Each of RGB, depth and segmentation is its own render pass; shadows and
    multisampling are on only with `SceneConfig.quality`.
    """

    def __init__(self, scene) -> None:
        self.scene = scene
        cfg = scene.config
        self.width, self.height = cfg.width, cfg.height
        m = scene.model  # room for every geom, flex, tendon wrap and site twice: a tenth of the default 10,000,
        # whose allocation was most of a renderer's start (one per scene built: per trial, per dataset sequence)
        self.renderer = mujoco.Renderer(m, height=cfg.height, width=cfg.width,
                                        max_geom=2 * (m.ngeom + m.nflex + m.nwrap + m.nsite) + 200)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [0, 0, 1, 0, 0, 0]  # visual geoms only (robot and parts in group 2)
        self.option.geomgroup[0] = 1  # environment geoms (tray, table) are in group 0
        self.option.geomgroup[OCCLUDER_GROUP] = 1  # occlusion strips hide parts from the colour image only
        self.option.sitegroup[:] = 0
        self.depth_option = mujoco.MjvOption()  # the depth camera does not see the strips (S0's occlusion is
        self.depth_option.geomgroup[:] = self.option.geomgroup  # synthetic, in the image: the lift of every
        self.depth_option.geomgroup[OCCLUDER_GROUP] = 0  # proposer reads the parts' true surfaces)
        self.depth_option.sitegroup[:] = 0
        self._mask_cache = None
        # Without occlusion strips the depth pass draws the segmentation pass's geoms with its segment colours
        # (mujoco.Renderer's depth mode renders in them): one render then gives both (depth_and_segmentation)
        self._one_pass = not bool(np.any(m.geom_group == OCCLUDER_GROUP))
        self.geom_instance = np.full(scene.model.ngeom, -1, dtype=np.int32)
        self.flex_instance = np.full(max(scene.model.nflex, 1), -1, dtype=np.int32)
        for part in scene.parts:
            self.geom_instance[list(part.geom_ids)] = part.index
            if part.deformable:
                self.flex_instance[part.flex_id] = part.index

    def _update(self, camera: str, option: mujoco.MjvOption | None = None) -> None:
        self.renderer.update_scene(self.scene.data, camera=camera, scene_option=option or self.option)
        if self.renderer.scene.ngeom >= self.renderer.scene.maxgeom:  # MuJoCo would drop the rest unseen
            raise BinpickError(f"the render scene is full ({self.renderer.scene.maxgeom} geoms): some would not "
                               "be drawn")
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.scene.config.quality

    def intrinsics(self, camera: str) -> np.ndarray:
        return intrinsics_from_fovy(self.scene.model.camera(camera).fovy[0], self.width, self.height)

    def camera_pose(self, camera: str) -> np.ndarray:
        cam = self.scene.data.camera(camera)
        return camera_pose_from_mujoco(cam.xpos, cam.xmat)

    def rgb(self, camera: str) -> np.ndarray:
        self._update(camera)
        with timed("render"):
            return self.renderer.render().copy()

    def depth(self, camera: str) -> np.ndarray:
        self.renderer.enable_depth_rendering()
        try:
            self._update(camera, self.depth_option)
            with timed("render"):
                return self.renderer.render().astype(np.float32)
        finally:
            self.renderer.disable_depth_rendering()

    def _segmentation(self) -> np.ndarray:
        """The part instance of every pixel of the scene as updated: an RGB pass in MuJoCo's segment-id colours
        (mjRND_SEGMENT, mjRND_IDCOLOR: pixel colour r + 256 g + 65536 b = the drawn geom's segid + 1, 0 for the
        background) looked up in one table.  The same image as the renderer's segmentation mode, without its
        per-pixel (object id, object type) image."""
        scn = self.renderer.scene
        flags = scn.flags
        saved = flags[_SEGMENT], flags[_IDCOLOR]
        flags[_SEGMENT] = flags[_IDCOLOR] = 1
        try:
            with timed("render"):
                raw = self.renderer.render()
        finally:
            flags[_SEGMENT], flags[_IDCOLOR] = saved
        return self._instances(raw)

    def _instances(self, raw: np.ndarray) -> np.ndarray:
        """(H, W) int32 part instance per pixel of an (H, W, 3) uint8 image in segment-id colours of the scene as
        updated (-1: background or no part)."""
        scn = self.renderer.scene
        instance_of_segid = np.full(scn.ngeom + 1, -1, dtype=np.int32)  # index segid + 1; 0: background
        for j in range(scn.ngeom):
            g = scn.geoms[j]
            if g.segid >= 0 and g.objid >= 0:
                if g.objtype == _OBJ_GEOM:
                    instance_of_segid[g.segid + 1] = self.geom_instance[g.objid]
                elif g.objtype == _OBJ_FLEX:
                    instance_of_segid[g.segid + 1] = self.flex_instance[g.objid]
        segid = raw[..., 0].astype(np.int32)
        segid |= raw[..., 1].astype(np.int32) << 8
        segid |= raw[..., 2].astype(np.int32) << 16
        return instance_of_segid[segid]

    def segmentation(self, camera: str) -> np.ndarray:
        """(H, W) int32 part instance index per pixel, -1 where no part is seen."""
        self._update(camera)
        return self._segmentation()

    def depth_and_segmentation(self, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """depth(camera) and segmentation(camera), from one render pass where they can share it (no occlusion
        strips in the scene: the colour buffer of the depth pass holds the segment colours), else from two."""
        if not self._one_pass:
            return self.depth(camera), self.segmentation(camera)
        depth = self.depth(camera)
        raw = np.empty((self.height, self.width, 3), np.uint8)
        with timed("render"):  # the colour buffer the depth pass drew, read back, not drawn again
            mujoco.mjr_readPixels(raw, None, self.renderer._rect, self.renderer._mjr_context)
        # EGL, OSMesa and GLFW read bottom row first, as mujoco.Renderer flips them
        return depth, self._instances(np.flipud(raw) if self.renderer._gl_context else raw)

    def _image_boxes(self, camera: str, instances) -> dict[int, np.ndarray]:
        """Conservative image box (x0, y0, x1, y1) of each part: its geoms' bounding spheres projected."""
        m, d = self.scene.model, self.scene.data
        K, T = self.intrinsics(camera), self.camera_pose(camera)
        boxes = {}
        for inst in instances:
            part = self.scene.parts[inst]
            if part.deformable:  # its vertices, each with a small margin
                uv, z = project(self.scene.flex_vertices(part), K, T)
                r = 0.01 * K[0, 0] / np.maximum(z, 1e-6) + 2.0
                boxes[inst] = np.array([(uv[:, 0] - r).min(), (uv[:, 1] - r).min(), (uv[:, 0] + r).max(),
                                        (uv[:, 1] + r).max()])
                continue
            geoms = list(part.geom_ids)
            uv, z = project(d.geom_xpos[geoms], K, T)
            r = m.geom_rbound[geoms] * K[0, 0] / np.maximum(z, 1e-6) + 2.0
            boxes[inst] = np.array([(uv[:, 0] - r).min(), (uv[:, 1] - r).min(), (uv[:, 0] + r).max(),
                                    (uv[:, 1] + r).max()])
        return boxes

    def isolated_masks(self, camera: str, instances) -> dict[int, np.ndarray]:
        """Unoccluded silhouette (H, W) bool of each part, rendered with everything else moved away.

        Parts whose projected bounding boxes do not overlap share one render pass, so a
        sparse tray costs one pass and a dense pile a few.  Cached for an unchanged state."""
        instances = list(instances)
        key = (camera, tuple(instances), self.scene.data.qpos.tobytes())
        if self._mask_cache is not None and self._mask_cache[0] == key:
            return self._mask_cache[1]
        boxes = self._image_boxes(camera, instances)
        groups: list[list[int]] = []
        for inst in instances:
            b = boxes[inst]
            for group in groups:
                if all(b[2] < boxes[o][0] or boxes[o][2] < b[0] or b[3] < boxes[o][1] or boxes[o][3] < b[1]
                       for o in group):
                    group.append(inst)
                    break
            else:
                groups.append([inst])
        self._update(camera)
        scn = self.renderer.scene
        owner = np.array([self.geom_instance[scn.geoms[j].objid]
                          if scn.geoms[j].objtype == _OBJ_GEOM else -1
                          for j in range(scn.ngeom)])
        saved = [scn.geoms[j].pos.copy() for j in range(scn.ngeom)]
        faces = scn.flexface.reshape(-1, 3)  # a flex is drawn from its face vertices, not a geom position
        saved_faces = faces.copy()
        flex_rows = {p.index: slice(3 * scn.flexfaceadr[p.flex_id], 3 * (scn.flexfaceadr[p.flex_id]
                                                                          + scn.flexfaceused[p.flex_id]))
                     for p in self.scene.parts if p.deformable}
        masks = {}
        try:
            for group in groups:
                for j in range(scn.ngeom):
                    scn.geoms[j].pos[:] = saved[j] if owner[j] in group else (0.0, 0.0, _FAR)
                faces[:] = saved_faces
                for inst, rows in flex_rows.items():
                    if inst not in group:
                        faces[rows, 2] += _FAR
                seg = self._segmentation()
                for inst in group:
                    masks[inst] = seg == inst
        finally:
            for j in range(scn.ngeom):
                scn.geoms[j].pos[:] = saved[j]
            faces[:] = saved_faces
        self._mask_cache = (key, masks)
        return masks

    def frame(self, camera: str) -> Frame:
        """RGB, depth and segmentation of one camera, through the scene's sensor model."""
        rgb, (depth, seg), K = self.rgb(camera), self.depth_and_segmentation(camera), self.intrinsics(camera)
        sensor = self.scene.config.sensor
        if sensor.active:
            shiny_ids = [p.index for p in self.scene.parts if p.type.look.specular >= SHINY_SPECULAR]
            rgb, depth, seg = apply_sensor(rgb, depth, seg, K, sensor, self.scene.sensor_rng,
                                           np.isin(seg, shiny_ids) if shiny_ids else None)
        return Frame(rgb=rgb, depth=depth, seg=seg, K=K, T_world_camera=self.camera_pose(camera),
                     time=float(self.scene.data.time))

    def close(self) -> None:
        self.renderer.close()
