#!/usr/bin/env python3
"""Write a tiny ONNX model with the outputs of a YOLOv8/YOLO11-seg export, for tests.

The model's outputs do not depend on the image: they encode a fixed scene of known detections
for a 1242 x 375 image (a KITTI frame's size, so the letterbox into the 640 x 640 input pads top
and bottom), in the layout of an Ultralytics segmentation export:

  output0 [1, 4 + 80 + 32, N]: per candidate cx, cy, w, h (input pixels), 80 class scores,
                               32 mask coefficients;
  output1 [1, 32, 160, 160]:   mask prototypes (stride 4).

Each output is a Conv with all-zero 1x1 weights whose bias holds the wanted values, applied to
the global average of the input image, then reshaped. OpenCV's importer folds nodes whose inputs
are all constants, and a network output has to be a layer; the zero-weight Conv keeps the path
from the input (and OpenCV 4.6 runs GlobalAveragePool, Conv and Reshape at opset 12).

The scene (image coordinates with pixel i covering [i, i + 1), the Ultralytics convention; the
C++ test src/detect/instance_segmenter_test.cc holds the same table):

  car        0.90  [100, 150, 420, 340]  mask: a rectangle reaching past the box (crop test)
  car        0.70  [108, 156, 428, 344]  duplicate of the car, removed by NMS
  person     0.80  [600,  60, 760, 360]  mask: the ellipse inscribed in the box
  bus        0.60  [880,  90, 1180, 330] mask: inscribed ellipse
  truck      0.50  [900, 100, 1260, 340] overlaps the bus (other class: kept), clipped at 1242
  bicycle    0.10  [300,  50, 360, 120]  below the score threshold
  traffic light 0.70 [1000, 10, 1030, 80] not a movable class (dropped by the default filter)

Needs only onnx and numpy (Debian: python3-onnx). Usage: make_test_yoloseg.py OUT.onnx
"""

import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

IMAGE_W, IMAGE_H = 1242, 375
INPUT = 640
NC, NM = 80, 32
N = 16  # candidate slots; unused ones have zero scores
PROTO = INPUT // 4

# class index (COCO), score, second-best class and its score, box x1 y1 x2 y2, mask shape
# ("rect" with its own x1 y1 x2 y2, or "ellipse" inscribed in the box).
SCENE = [
    (2, 0.90, 7, 0.30, (100, 150, 420, 340), ("rect", (100, 120, 480, 340))),
    (2, 0.70, 7, 0.20, (108, 156, 428, 344), ("rect", (100, 120, 480, 340))),
    (0, 0.80, 1, 0.05, (600, 60, 760, 360), ("ellipse", None)),
    (5, 0.60, 7, 0.40, (880, 90, 1180, 330), ("ellipse", None)),
    (7, 0.50, 5, 0.45, (900, 100, 1260, 340), ("rect", (900, 100, 1260, 340))),
    (1, 0.10, 3, 0.05, (300, 50, 360, 120), ("rect", (300, 50, 360, 120))),
    (9, 0.70, 0, 0.00, (1000, 10, 1030, 80), ("rect", (1000, 10, 1030, 80))),
]


def letterbox():
    """The scale per axis and the padding of the 640 x 640 letterbox (what the C++ side does)."""
    r = min(INPUT / IMAGE_W, INPUT / IMAGE_H)
    new_w, new_h = int(IMAGE_W * r + 0.5), int(IMAGE_H * r + 0.5)
    return new_w / IMAGE_W, new_h / IMAGE_H, (INPUT - new_w) // 2, (INPUT - new_h) // 2


def signed_distance(shape, box, x, y):
    """Approximate signed distance (image pixels, > 0 inside) of points to a mask shape."""
    kind, rect = shape
    if kind == "rect":
        x1, y1, x2, y2 = rect
        inside = np.minimum(np.minimum(x - x1, x2 - x), np.minimum(y - y1, y2 - y))
        dx = np.maximum(np.maximum(x1 - x, x - x2), 0)
        dy = np.maximum(np.maximum(y1 - y, y - y2), 0)
        return np.where(inside > 0, inside, -np.hypot(dx, dy))
    x1, y1, x2, y2 = box
    a, b = (x2 - x1) / 2, (y2 - y1) / 2
    rho = np.hypot((x - (x1 + x2) / 2) / a, (y - (y1 + y2) / 2) / b)
    return (1 - rho) * min(a, b)


def build_outputs():
    sx, sy, pad_x, pad_y = letterbox()
    det = np.zeros((4 + NC + NM, N), np.float32)
    protos = np.zeros((NM, PROTO, PROTO), np.float32)
    # Image coordinates of the prototype cell centres (cell u covers input [4u, 4u + 4)).
    centres = (np.arange(PROTO) * 4 + 2).astype(np.float64)
    px, py = np.meshgrid((centres - pad_x) / sx, (centres - pad_y) / sy)
    for j, (cls, score, cls2, score2, box, shape) in enumerate(SCENE):
        x1, y1, x2, y2 = box
        ix1, ix2 = x1 * sx + pad_x, x2 * sx + pad_x
        iy1, iy2 = y1 * sy + pad_y, y2 * sy + pad_y
        det[0:4, j] = [(ix1 + ix2) / 2, (iy1 + iy2) / 2, ix2 - ix1, iy2 - iy1]
        det[4 + cls, j] = score
        det[4 + cls2, j] = max(det[4 + cls2, j], score2)
        # One prototype per candidate (the duplicate reuses the car's): logit 1 per pixel of
        # signed distance, so the 0.5 level of the upsampled sigmoid lies on the shape's edge.
        k = 0 if j == 1 else j
        det[4 + NC + k, j] = 1.0
        protos[k] = np.clip(signed_distance(shape, box, px, py), -12, 12)
    return det, protos


def constant_from_input(name, values, pooled):
    """Nodes and initialisers computing `values` (any shape) as Conv(pooled; 0, bias) + Reshape."""
    flat = values.reshape(-1).astype(np.float32)
    w = numpy_helper.from_array(np.zeros((flat.size, 3, 1, 1), np.float32), name + "_w")
    b = numpy_helper.from_array(flat, name + "_b")
    shape = numpy_helper.from_array(np.array((1,) + values.shape, np.int64), name + "_shape")
    nodes = [
        helper.make_node(
            "Conv", [pooled, name + "_w", name + "_b"], [name + "_flat"], kernel_shape=[1, 1]
        ),
        helper.make_node("Reshape", [name + "_flat", name + "_shape"], [name]),
    ]
    return nodes, [w, b, shape]


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: make_test_yoloseg.py OUT.onnx")
    det, protos = build_outputs()
    nodes = [helper.make_node("GlobalAveragePool", ["images"], ["pooled"])]
    inits = []
    # The prototypes first, so that they are not the first output: readers must find the two
    # outputs by shape.
    for name, values in (("output1", protos), ("output0", det)):
        n, i = constant_from_input(name, values, "pooled")
        nodes += n
        inits += i
    graph = helper.make_graph(
        nodes,
        "test_yoloseg",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, INPUT, INPUT])],
        [
            helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + NC + NM, N]),
            helper.make_tensor_value_info("output1", TensorProto.FLOAT, [1, NM, PROTO, PROTO]),
        ],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 12)])
    model.ir_version = 7
    onnx.checker.check_model(model)
    onnx.save(model, sys.argv[1])


if __name__ == "__main__":
    main()
