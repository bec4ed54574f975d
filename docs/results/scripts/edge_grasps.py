"""edge_grasps.py EVAL_DIR...: success of the grasps centred within 2 cm of the workspace edge against
the others, and the objects lost after each kind, from an evaluation's episodes.jsonl."""
import json, sys
X0, X1, Y0, Y1 = -0.724, -0.276, -0.224, 0.224
for d in sys.argv[1:]:
    rows = [json.loads(l) for l in open(f"{d}/episodes.jsonl")]
    e = [0, 0]; o = [0, 0]; lost_e = lost_o = 0
    prev = {}
    for r in rows:
        key = r["run"]; po = r["pushed_out"] or 0
        newly = max(po - prev.get(key, 0), 0); prev[key] = po  # an object grasped back from outside lowers the count
        if r["primitive"] != "grasp":
            continue
        x, y = r["position"][:2]
        near = min(x - X0, X1 - x, y - Y0, Y1 - y) < 0.02
        c = e if near else o
        c[0] += 1; c[1] += r["grasp_success"]
        if newly > 0:
            if near: lost_e += newly
            else: lost_o += newly
    print(f"{d.split('/')[-1]}: edge grasps {e[1]}/{e[0]} = {e[1]/max(e[0],1):.2f}, others {o[1]}/{o[0]} = {o[1]/max(o[0],1):.3f}; lost after edge grasps {lost_e}, after others {lost_o}")
