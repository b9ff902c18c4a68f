#!/usr/bin/env python3
"""Builds tiny ONNX models with the exact signatures and metadata of a REACT export and
of an Ultralytics YOLO export, whose outputs follow coloured squares in the image.

No weights, no torch: each class is a colour; its mask (channel thresholds) is
projected on the axes with ReduceMax, and the box edges are the first and last
non-zero rows and columns (ReduceMax over ramps). A class absent from the image gets
score 0. Relations are computed from the boxes:

  hand holding cup   1 when the hand's and the cup's boxes touch (gap <= 0 px),
                     falling to 0 at a gap of 10 px
  cup on tray/shelf  1 when the cup's centre is 5 px or more inside the box, 0 outside

Usage: make_models.py OUT_DIR   (writes react.onnx, react_dist.onnx, yolo.onnx,
                                 bad_outputs.onnx, bad_meta.onnx, and the hostile
                                 models of hostile(): huge_input.onnx,
                                 many_boxes.onnx, nan_boxes.onnx, boxes_3d.onnx,
                                 bad_rel_classes.onnx)
"""
import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

S = 640
# class name -> (R, G, B) conditions: 1 means > 0.7, 0 means < 0.3
COLOURS = {
    "hand": (1, 0, 0),   # red
    "cup": (0, 0, 1),    # blue
    "tray": (0, 1, 0),   # green
    "shelf": (1, 1, 1),  # white
}
CLASSES = list(COLOURS)
PREDICATES = ["__background__", "on", "holding", "near"]


class G:
    def __init__(self):
        self.nodes, self.inits, self.n = [], [], 0

    def name(self, p):
        self.n += 1
        return f"{p}_{self.n}"

    def const(self, value, dtype=np.float32):
        n = self.name("c")
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), n))
        return n

    def op(self, kind, inputs, **attrs):
        out = self.name(kind.lower())
        self.nodes.append(helper.make_node(kind, inputs, [out], **attrs))
        return out


def masks(g, x):
    """x: (1,3,S,S) -> per class a float mask (1,1,S,S)."""
    chans = [g.op("Slice", [x, g.const([c], np.int64), g.const([c + 1], np.int64), g.const([1], np.int64)]) for c in range(3)]
    hi = [g.op("Greater", [c, g.const(0.7)]) for c in chans]
    lo = [g.op("Less", [c, g.const(0.3)]) for c in chans]
    out = {}
    for cls, cond in COLOURS.items():
        m = hi[0] if cond[0] else lo[0]
        for k in (1, 2):
            m = g.op("And", [m, hi[k] if cond[k] else lo[k]])
        out[cls] = g.op("Cast", [m], to=TensorProto.FLOAT)
    return out


def box(g, m):
    """mask (1,1,S,S) -> (x1, y1, x2, y2, present) as (1,) tensors."""
    ramp = g.const(np.arange(S, dtype=np.float32))
    rev = g.const(np.arange(S, dtype=np.float32)[::-1].copy())
    cols = g.op("ReduceMax", [m], axes=[0, 1, 2], keepdims=0)  # (S,)
    rows = g.op("ReduceMax", [m], axes=[0, 1, 3], keepdims=0)
    def first_last(p):
        last = g.op("ReduceMax", [g.op("Mul", [p, ramp])], axes=[0], keepdims=1)
        first = g.op("Sub", [g.const([S - 1.0]), g.op("ReduceMax", [g.op("Mul", [p, rev])], axes=[0], keepdims=1)])
        return first, g.op("Add", [last, g.const([1.0])])
    x1, x2 = first_last(cols)
    y1, y2 = first_last(rows)
    present = g.op("ReduceMax", [cols], axes=[0], keepdims=1)
    return x1, y1, x2, y2, present


def clip01(g, v):
    return g.op("Clip", [v, g.const(0.0), g.const(1.0)])


def react(dist):
    g = G()
    x = "images"
    ms = masks(g, x)
    boxes = {c: box(g, ms[c]) for c in CLASSES}
    rows = []
    score = {}
    for i, c in enumerate(CLASSES):
        x1, y1, x2, y2, p = boxes[c]
        score[c] = g.op("Mul", [p, g.const([0.9])])
        rows.append(g.op("Concat", [x1, y1, x2, y2, g.const([float(i + 1)]), score[c]], axis=0))
    boxes_out = g.op("Reshape", [g.op("Concat", rows, axis=0), g.const([len(CLASSES), 6], np.int64)])
    # hand holding cup: gap between the boxes.
    hx1, hy1, hx2, hy2, _ = boxes["hand"]
    cx1, cy1, cx2, cy2, _ = boxes["cup"]
    gaps = [g.op("Sub", [hx1, cx2]), g.op("Sub", [cx1, hx2]), g.op("Sub", [hy1, cy2]), g.op("Sub", [cy1, hy2])]
    gap = g.op("Max", gaps)
    holding = clip01(g, g.op("Sub", [g.const([1.0]), g.op("Div", [gap, g.const([10.0])])]))
    # cup on X: the cup centre's depth inside X's box.
    ccx = g.op("Mul", [g.op("Add", [cx1, cx2]), g.const([0.5])])
    ccy = g.op("Mul", [g.op("Add", [cy1, cy2]), g.const([0.5])])
    def inside(c):
        x1, y1, x2, y2, _ = boxes[c]
        d = g.op("Min", [g.op("Sub", [ccx, x1]), g.op("Sub", [x2, ccx]), g.op("Sub", [ccy, y1]), g.op("Sub", [y2, ccy])])
        return clip01(g, g.op("Div", [d, g.const([5.0])]))
    rels = [
        (0, 1, 2, holding),            # hand holding cup
        (1, 2, 1, inside("tray")),     # cup on tray
        (1, 3, 1, inside("shelf")),    # cup on shelf
    ]
    rel_rows, dist_rows = [], []
    for s, o, label, r in rels:
        trip = g.op("Mul", [g.op("Mul", [r, score[CLASSES[s]]]), score[CLASSES[o]]])
        rel_rows.append(g.op("Concat", [g.const([float(s), float(o), float(label)]), trip, r], axis=0))
        parts = []
        for k in range(len(PREDICATES)):
            if k == 0:
                parts.append(g.op("Sub", [g.const([1.0]), r]))
            elif k == label:
                parts.append(r)
            else:
                parts.append(g.const([0.0]))
        dist_rows.append(g.op("Concat", parts, axis=0))
    rels_out = g.op("Reshape", [g.op("Concat", rel_rows, axis=0), g.const([len(rels), 5], np.int64)])
    outs = [("boxes", boxes_out, [len(CLASSES), 6]), ("rels", rels_out, [len(rels), 5])]
    if dist:
        d = g.op("Reshape", [g.op("Concat", dist_rows, axis=0), g.const([len(rels), len(PREDICATES)], np.int64)])
        outs.append(("rel_dists", d, [len(rels), len(PREDICATES)]))
    for name, src, _ in outs:
        g.nodes.append(helper.make_node("Identity", [src], [name]))
    graph = helper.make_graph(
        g.nodes, "tiny_react",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, S, S])],
        [helper.make_tensor_value_info(n, TensorProto.FLOAT, shape) for n, _, shape in outs],
        g.inits,
    )
    return finish(graph, {"obj_classes": json.dumps(CLASSES), "rel_classes": json.dumps(PREDICATES)})


def yolo():
    """Ultralytics layout: (1, 4 + nc, anchors). Two anchors per class: the box, and the
    box grown by 2 px with a lower score (NMS must merge them)."""
    g = G()
    ms = masks(g, "images")
    nc = len(CLASSES)
    cols = []
    for i, c in enumerate(CLASSES):
        x1, y1, x2, y2, p = box(g, ms[c])
        cx = g.op("Mul", [g.op("Add", [x1, x2]), g.const([0.5])])
        cy = g.op("Mul", [g.op("Add", [y1, y2]), g.const([0.5])])
        w = g.op("Sub", [x2, x1])
        h = g.op("Sub", [y2, y1])
        for grow, conf in ((0.0, 0.9), (2.0, 0.6)):
            onehot = [g.op("Mul", [p, g.const([conf if k == i else 0.0])]) for k in range(nc)]
            col = g.op("Concat", [cx, cy, g.op("Add", [w, g.const([grow])]), g.op("Add", [h, g.const([grow])])] + onehot, axis=0)
            cols.append(g.op("Unsqueeze", [col, g.const([1], np.int64)]))
    out = g.op("Concat", cols, axis=1)  # (4 + nc, anchors)
    out = g.op("Unsqueeze", [out, g.const([0], np.int64)])
    g.nodes.append(helper.make_node("Identity", [out], ["output0"]))
    graph = helper.make_graph(
        g.nodes, "tiny_yolo",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, S, S])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + nc, 2 * nc])],
        g.inits,
    )
    names = "{" + ", ".join(f"{i}: '{c}'" for i, c in enumerate(CLASSES)) + "}"
    return finish(graph, {"names": names, "imgsz": "[640, 640]", "stride": "32", "task": "detect"})


def bad_outputs():
    """A REACT-like model whose outputs are boxes and scores: no rels."""
    g = G()
    m = masks(g, "images")["cup"]
    x1, y1, x2, y2, p = box(g, m)
    b = g.op("Concat", [x1, y1, x2, y2, g.const([2.0]), p], axis=0)
    g.nodes.append(helper.make_node("Identity", [g.op("Unsqueeze", [b, g.const([0], np.int64)])], ["boxes"]))
    g.nodes.append(helper.make_node("Identity", [p], ["scores"]))
    graph = helper.make_graph(
        g.nodes, "bad",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, S, S])],
        [helper.make_tensor_value_info("boxes", TensorProto.FLOAT, [1, 6]),
         helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1])],
        g.inits,
    )
    return finish(graph, {"obj_classes": json.dumps(CLASSES)})


def constant_react(boxes, rels, side=S, meta=None):
    """A REACT export whose outputs are constants (plus 0 times the image's maximum, so
    that the graph reads its input): for outputs no real model should give."""
    g = G()
    zero = g.op("Mul", [g.op("ReduceMax", ["images"], keepdims=0), g.const(0.0)])
    outs = []
    for name, value in (("boxes", boxes), ("rels", rels)):
        value = np.asarray(value, dtype=np.float32)
        g.nodes.append(helper.make_node("Add", [g.const(value), zero], [name]))
        outs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(value.shape)))
    graph = helper.make_graph(
        g.nodes, "constant_react",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, side, side])],
        outs, g.inits,
    )
    names = {"obj_classes": json.dumps(CLASSES), "rel_classes": json.dumps(PREDICATES)}
    names.update(meta or {})
    return finish(graph, names)


def hostile(out):
    """Models an adversary could hand to grasp perceive: each must be refused with a
    message naming what is wrong, never a panic or an allocation without bound."""
    one_box = [[10.0, 10.0, 50.0, 50.0, 1.0, 0.9]]
    no_rels = np.zeros((0, 5), dtype=np.float32)
    # A declared input of 200,000 x 200,000 pixels: 480 GB of floats.
    onnx.save(constant_react(one_box, no_rels, side=200000), os.path.join(out, "huge_input.onnx"))
    # 20,000 boxes a frame, all above the threshold, in a grid of 4 x 4 px cells.
    i = np.arange(20000, dtype=np.float32)
    x, y = (i % 150) * 4.0, (i // 150) * 4.0
    many = np.stack([x, y, x + 3.0, y + 3.0, np.full_like(i, 2.0), 0.5 + (i % 7) / 20.0], axis=1)
    onnx.save(constant_react(many, no_rels), os.path.join(out, "many_boxes.onnx"))
    # A NaN corner.
    onnx.save(constant_react([[10.0, float("nan"), 50.0, 50.0, 1.0, 0.9]], no_rels),
              os.path.join(out, "nan_boxes.onnx"))
    # boxes of three dimensions (2, 1, 6): no batch of 1 in front.
    onnx.save(constant_react([one_box, one_box], no_rels), os.path.join(out, "boxes_3d.onnx"))
    # A second background-like name in rel_classes: label 2 would be no predicate.
    m = react(False)
    for p in m.metadata_props:
        if p.key == "rel_classes":
            p.value = json.dumps(["__background__", "holding", "bg"])
    onnx.save(m, os.path.join(out, "bad_rel_classes.onnx"))


def finish(graph, meta):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="grasp-tests")
    model.ir_version = 8
    for k, v in meta.items():
        p = model.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(model)
    return model


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    onnx.save(react(False), os.path.join(out, "react.onnx"))
    onnx.save(react(True), os.path.join(out, "react_dist.onnx"))
    onnx.save(yolo(), os.path.join(out, "yolo.onnx"))
    onnx.save(bad_outputs(), os.path.join(out, "bad_outputs.onnx"))
    m = react(False)
    for p in m.metadata_props:
        if p.key == "obj_classes":
            p.value = "hand, cup"  # not JSON
    onnx.save(m, os.path.join(out, "bad_meta.onnx"))
    hostile(out)


if __name__ == "__main__":
    main()
