"""edge_grasps.py EVAL_DIR...: success of the grasps centred within 2 cm of the workspace edge
against the others, and the objects lost after each kind, from an evaluation's episodes.jsonl."""

import json
import sys

from pushgrasp.workspace import Workspace

WORKSPACE = Workspace()  # the default box, which every evaluation read here used

for d in sys.argv[1:]:
    rows = [json.loads(line) for line in open(f"{d}/episodes.jsonl")]
    edge, other = [0, 0], [0, 0]  # grasps, successes
    lost_edge = lost_other = 0
    pushed_out_before: dict = {}
    for r in rows:
        pushed_out = r["pushed_out"] or 0
        run = (r.get("scenario"), r["run"])  # run numbers restart with each scenario
        # an object grasped back from outside lowers the count
        newly = max(pushed_out - pushed_out_before.get(run, 0), 0)
        pushed_out_before[run] = pushed_out
        if r["primitive"] != "grasp":
            continue
        x, y = r["position"][:2]
        near = not WORKSPACE.contains(x, y, margin=0.02)
        counts = edge if near else other
        counts[0] += 1
        counts[1] += r["grasp_success"]
        if near:
            lost_edge += newly
        else:
            lost_other += newly
    print(
        f"{d.split('/')[-1]}: edge grasps {edge[1]}/{edge[0]} = {edge[1] / max(edge[0], 1):.2f}, "
        f"others {other[1]}/{other[0]} = {other[1] / max(other[0], 1):.3f}; "
        f"lost after edge grasps {lost_edge}, after others {lost_other}"
    )
