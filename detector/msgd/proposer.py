"""S4's detector behind the Proposer interface: the best grasp rectangles become parallel-jaw
grasps (centre, the rectangle's jaw angle, its opening less the executor's margins).  The
detector knows no classes (class_id -1): cells that sort by class cannot use it."""

from __future__ import annotations

from pathlib import Path

from binpick.detector.candidates import GraspCandidate
from binpick.detector.dataset import rectangle_corners
from binpick.detector.msgd.infer import predict
from binpick.detector.weights_file import MSGD, WEIGHTS_DIR, load_weights
from binpick.detector.yolo.proposer import recipe
from binpick.sim.errors import ConfigError
from binpick.sim.observation import Observation
from binpick.sim.robot import JAW_MARGIN_M


class MSGDProposer:
    """weights: a weights file (default: the shipped msgd.pt).  top: rectangles proposed."""

    name = "msgd"

    def __init__(self, *, weights: str | None = None, top: int = 5) -> None:
        if top < 1:
            raise ConfigError(f"top must be >= 1, got {top}")
        self.net = load_weights(Path(str(weights)) if weights is not None else WEIGHTS_DIR / "msgd.pt", MSGD)
        self.top, self.label, self.backend = top, self.net.cfg.label, "torch"
        self.recipe = recipe(self.net.weights_extra.get("train_config", {}))
        self.weights_sha256 = self.net.weights_sha256

    def reset(self, seed: int) -> None:
        pass

    def propose(self, frame: Observation) -> list[GraspCandidate]:
        r = predict(self.net, frame.rgb, frame.depth, top=self.top)
        out = []
        for (x, y, w, h, theta), score in zip(r.rects, r.scores, strict=True):
            depth = frame.depth[min(max(int(y), 0), frame.shape[0] - 1), min(max(int(x), 0), frame.shape[1] - 1)]
            px_per_m = frame.K[0, 0] / depth if depth > 0 else frame.K[0, 0] / 0.5
            width = max(1.0, float(w) - 2 * JAW_MARGIN_M * px_per_m)  # the rectangle is the opened jaw
            out.append(GraspCandidate(u=float(x), v=float(y), angle=float(theta), width_px=width, score=float(score),
                                      rect=rectangle_corners((x, y), float(theta), float(w), float(h))))
        return out
