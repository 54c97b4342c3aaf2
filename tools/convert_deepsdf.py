#!/usr/bin/env python3
"""Convert a DeepSDF / DSP-SLAM decoder checkpoint to a DSP-SLAM++ decoder file (.dsdf).

The checkpoint is DeepSDF's PyTorch pickle {"epoch", "model_state_dict"} with the keys
`module.lin{i}.weight_g / weight_v / bias` (weight norm) or `lin{i}.weight / bias` (plain).
Weight norm is folded into plain weights (W = g · v / |v| per output row), the architecture
(code size, layers, width, re-injection layers) is read off the weight shapes, and the file
records the rotation and scale from DeepSDF's canonical frame (unit sphere, y up, length along z)
to the normalised object frame of DESIGN §5 (x forward, y left, z up). The file format is
docs/decoder_format.md.

Needs PyTorch (Debian: `apt-get install python3-torch`) for this tool only; nothing at run time
uses Python.

Usage:
  tools/convert_deepsdf.py CHECKPOINT OUT.dsdf --class car [--latent-codes LATENT.pth]
      [--rotation "0 0 1 1 0 0 0 1 0"] [--scale 1] [--metres-per-unit 2.3] [--specs specs.json]
  tools/convert_deepsdf.py --parity-case DIR   # random DeepSDF checkpoint + reference outputs

Default rotation (p_obj = R · p_canon): object x (forward) = canonical z (DeepSDF's length axis),
object y (left) = canonical x, object z (up) = canonical y; a cyclic permutation, det = +1.
If your checkpoint's cars face −z, pass --rotation "0 0 -1 -1 0 0 0 1 0".
"""

import argparse
import json
import math
import os
import re
import struct
import sys
import zlib

MAGIC = b"\x89DSDF\r\n\x1a"
VERSION = 1
DEFAULT_ROTATION = [0, 0, 1, 1, 0, 0, 0, 1, 0]



def fold_layers(state):
    """[(W (out x in) as list of rows of float32, b)] in layer order, as torch tensors."""
    import torch

    state = {re.sub(r"^module\.", "", k): v for k, v in state.items()}
    if any(k.startswith("bn") for k in state):
        raise SystemExit("error: checkpoint uses LayerNorm layers (weight_norm false with "
                         "norm_layers): not supported by the decoder format")
    indices = sorted({int(m.group(1)) for k in state for m in [re.match(r"lin(\d+)\.", k)] if m})
    if not indices or indices != list(range(len(indices))):
        raise SystemExit(f"error: expected keys lin0..linN, found layers {indices}")
    layers = []
    for i in indices:
        p = f"lin{i}."
        if p + "weight_g" in state and p + "weight_v" in state:
            g = state[p + "weight_g"].float()
            v = state[p + "weight_v"].float()
            # torch.nn.utils.weight_norm(dim=0): per output row.
            norm = v.flatten(1).norm(dim=1).reshape(g.shape)
            w = v * (g / norm)
        elif p + "weight" in state:
            w = state[p + "weight"].float()
        else:
            raise SystemExit(f"error: layer lin{i} has neither weight nor weight_g/weight_v")
        if p + "bias" not in state:
            raise SystemExit(f"error: layer lin{i} has no bias")
        b = state[p + "bias"].float()
        if not torch.isfinite(w).all() or not torch.isfinite(b).all():
            raise SystemExit(f"error: layer lin{i} has non-finite values")
        layers.append((w.contiguous(), b.contiguous()))
    return layers


def infer_architecture(layers):
    in0 = layers[0][0].shape[1]
    code_size = in0 - 3
    if code_size < 1:
        raise SystemExit(f"error: first layer has {in0} inputs; expected code_size + 3")
    hidden = len(layers) - 1
    if layers[-1][0].shape[0] != 1:
        raise SystemExit("error: the last layer must have one output")
    reinject = []
    width = None
    for l in range(1, len(layers)):
        prev_out = layers[l - 1][0].shape[0]
        cols = layers[l][0].shape[1]
        if cols == prev_out + code_size + 3:
            reinject.append(l)
        elif cols != prev_out:
            raise SystemExit(f"error: lin{l} has {cols} inputs, lin{l-1} gives {prev_out} "
                             "(xyz_in_all or another unsupported variant?)")
    for l in range(hidden):
        out = layers[l][0].shape[0]
        if l + 1 in reinject:
            out += code_size + 3
        if width is None:
            width = out
        elif out != width:
            raise SystemExit(f"error: hidden layer {l} is {out} wide, expected {width}")
    if reinject and reinject[-1] >= hidden:
        raise SystemExit("error: re-injection into the output layer is not supported")
    return code_size, hidden, width, reinject


def write_decoder(path, class_name, code_size, hidden, width, reinject, rotation, scale,
                  metres_per_unit, mean_box, clamp, code_reg, provenance, mean_code,
                  training_codes, layers):
    out = bytearray()

    def u32(v):
        out.extend(struct.pack("<I", v))

    def i32(v):
        out.extend(struct.pack("<i", v))

    def f32(v):
        out.extend(struct.pack("<f", v))

    def string(s):
        data = s.encode("utf-8")
        u32(len(data))
        out.extend(data)

    out.extend(MAGIC)
    u32(VERSION)
    string(class_name)
    i32(code_size)
    i32(hidden)
    i32(width)
    u32(len(reinject))
    for l in reinject:
        i32(l)
    for v in rotation:
        f32(v)
    f32(scale)
    f32(metres_per_unit)
    for v in mean_box:
        f32(v)
    f32(clamp)
    f32(code_reg)
    string(provenance)
    for v in mean_code:
        f32(v)
    u32(len(training_codes))
    for code in training_codes:
        for v in code:
            f32(v)
    u32(len(layers))
    for w, b in layers:
        rows, cols = w.shape
        u32(rows)
        u32(cols)
        out.extend(w.numpy().astype("<f4").tobytes(order="C"))  # row-major
        out.extend(b.numpy().astype("<f4").tobytes())
    out.extend(struct.pack("<I", zlib.crc32(bytes(out)) & 0xFFFFFFFF))
    tmp = str(path) + ".partial"
    with open(tmp, "wb") as f:
        f.write(out)
    os.replace(tmp, path)


def check_rotation(r):
    import numpy as np

    m = np.array(r, dtype=np.float64).reshape(3, 3)
    if np.abs(m.T @ m - np.eye(3)).max() > 1e-4 or np.linalg.det(m) < 0:
        raise SystemExit("error: --rotation is not a rotation matrix (orthonormal, det +1)")


def load_codes(path):
    import torch

    data = torch.load(path, map_location="cpu")
    if isinstance(data, dict):
        data = data.get("latent_codes", data)
        if isinstance(data, dict):
            data = data.get("weight", data)
    if not hasattr(data, "shape") or data.dim() < 2:
        raise SystemExit(f"error: {path}: no latent code matrix found")
    return data.reshape(data.shape[0], -1).float()


def convert(args):
    import torch

    ckpt = torch.load(args.checkpoint, map_location="cpu")
    state = ckpt.get("model_state_dict", ckpt) if isinstance(ckpt, dict) else None
    if not isinstance(state, dict):
        raise SystemExit(f"error: {args.checkpoint}: no model_state_dict")
    specs = {}
    if args.specs:
        with open(args.specs) as f:
            specs = json.load(f)
        net = specs.get("NetworkSpecs", {})
        if net.get("use_tanh", False):
            raise SystemExit("error: use_tanh true (a second tanh) is not supported")
        if net.get("xyz_in_all", False):
            raise SystemExit("error: xyz_in_all is not supported")
    layers = fold_layers(state)
    code_size, hidden, width, reinject = infer_architecture(layers)
    if specs.get("CodeLength") not in (None, code_size):
        raise SystemExit(f"error: specs CodeLength {specs['CodeLength']} != {code_size}")
    rotation = [float(x) for x in args.rotation.split()] if args.rotation else DEFAULT_ROTATION
    if len(rotation) != 9:
        raise SystemExit("error: --rotation needs 9 numbers (row-major)")
    check_rotation(rotation)
    codes = []
    mean_code = [0.0] * code_size
    if args.latent_codes:
        c = load_codes(args.latent_codes)
        if c.shape[1] != code_size:
            raise SystemExit(f"error: latent codes have {c.shape[1]} values, network needs "
                             f"{code_size}")
        mean_code = c.mean(dim=0).tolist()
        if not args.no_training_codes:
            codes = c.tolist()
    epoch = ckpt.get("epoch", "?") if isinstance(ckpt, dict) else "?"
    provenance = (f"converted by tools/convert_deepsdf.py from {os.path.basename(args.checkpoint)}"
                  f" (epoch {epoch}); DeepSDF auto-decoder, weight norm folded; canonical frame "
                  f"y up, length along z, unit sphere; rotation {rotation}, scale {args.scale}")
    if args.note:
        provenance += "\n" + args.note
    write_decoder(args.out, args.class_name, code_size, hidden, width, reinject, rotation,
                  args.scale, args.metres_per_unit, [0.0, 0.0, 0.0], 0.1 * args.scale, 1e-4,
                  provenance, mean_code, codes, layers)
    print(f"wrote {args.out}: class {args.class_name}, code {code_size}, {hidden}x{width}, "
          f"reinject {reinject}, {sum(w.numel() + b.numel() for w, b in layers)} parameters")


# ---------------------------------------------------------------------------------------------
# Parity case: a random DeepSDF decoder (the original's layer layout and weight norm), saved as
# a checkpoint, converted, and evaluated by PyTorch on random inputs.

def deepsdf_decoder(latent_size, dims, latent_in):
    import torch
    import torch.nn as nn

    class Decoder(nn.Module):
        """DeepSDF's networks/deep_sdf_decoder.py Decoder with weight norm, eval mode."""

        def __init__(self):
            super().__init__()
            full = [latent_size + 3] + dims + [1]
            self.num_layers = len(full)
            self.latent_in = latent_in
            for layer in range(self.num_layers - 1):
                if layer + 1 in latent_in:
                    out_dim = full[layer + 1] - full[0]
                else:
                    out_dim = full[layer + 1]
                setattr(self, "lin" + str(layer),
                        nn.utils.weight_norm(nn.Linear(full[layer], out_dim)))
            self.relu = nn.ReLU()
            self.th = nn.Tanh()

        def forward(self, inp):
            x = inp
            for layer in range(self.num_layers - 1):
                lin = getattr(self, "lin" + str(layer))
                if layer in self.latent_in:
                    x = torch.cat([x, inp], 1)
                x = lin(x)
                if layer < self.num_layers - 2:
                    x = self.relu(x)
            return self.th(x)

    return Decoder()


def parity_case(directory):
    import torch

    torch.manual_seed(1234)
    os.makedirs(directory, exist_ok=True)
    latent, dims, latent_in = 64, [512] * 8, (4,)
    dec = deepsdf_decoder(latent, dims, latent_in)
    with torch.no_grad():
        # Make g differ from |v| so that folding the weight norm is really tested.
        for layer in range(dec.num_layers - 1):
            lin = getattr(dec, "lin" + str(layer))
            # and scale it up so that activations keep their size through 9 layers and the
            # outputs are O(0.1–1), not ~0.
            lin.weight_g.mul_(torch.empty_like(lin.weight_g).uniform_(2.0, 3.0))
            lin.bias.uniform_(-0.05, 0.05)
    model = torch.nn.DataParallel(dec)  # keys "module.lin{i}.weight_g" as in DSP-SLAM's files
    ckpt_path = os.path.join(directory, "deepsdf_random.pth")
    torch.save({"epoch": 2000, "model_state_dict": model.state_dict()}, ckpt_path)
    codes = torch.randn(4, latent) * 0.5
    lat_path = os.path.join(directory, "latent_codes.pth")
    torch.save({"epoch": 2000, "latent_codes": {"weight": codes}}, lat_path)
    args = argparse.Namespace(checkpoint=ckpt_path, out=os.path.join(directory, "deepsdf.dsdf"),
                              class_name="car", latent_codes=lat_path, rotation=None, scale=1.0,
                              metres_per_unit=0.0, specs=None, note="parity case",
                              no_training_codes=False)
    convert(args)
    # Reference outputs: 4 codes x 1000 canonical points.
    n = 1000
    pts = torch.rand(4, n, 3) * 2.0 - 1.0
    dec.eval()
    with open(os.path.join(directory, "parity.bin"), "wb") as f:
        f.write(struct.pack("<II", 4, n))
        with torch.no_grad():
            for c in range(4):
                inp = torch.cat([codes[c].expand(n, latent), pts[c]], 1)
                sdf = dec(inp).reshape(-1)
                f.write(codes[c].numpy().astype("<f4").tobytes())
                f.write(pts[c].numpy().astype("<f4").tobytes())  # n x 3, point-major
                f.write(sdf.numpy().astype("<f4").tobytes())
    print(f"wrote parity case to {directory}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", nargs="?", help="DeepSDF checkpoint (.pth)")
    parser.add_argument("out", nargs="?", help="decoder file to write (.dsdf)")
    parser.add_argument("--class", dest="class_name", default="", help="class name, e.g. car")
    parser.add_argument("--latent-codes", help="DeepSDF LatentCodes/*.pth (mean code, codes)")
    parser.add_argument("--no-training-codes", action="store_true",
                        help="store only the mean of --latent-codes")
    parser.add_argument("--rotation", help="9 numbers, row-major R with p_obj = R p_canon")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="k: p_norm = k R p_canon (default 1)")
    parser.add_argument("--metres-per-unit", type=float, default=0.0,
                        help="metres per normalised unit of the mean shape (0 = unknown)")
    parser.add_argument("--specs", help="DeepSDF specs.json (checked for unsupported options)")
    parser.add_argument("--note", default="", help="extra provenance text")
    parser.add_argument("--parity-case", metavar="DIR",
                        help="write a random checkpoint, its conversion and reference outputs")
    args = parser.parse_args()
    try:
        import torch  # noqa: F401
    except ImportError:
        raise SystemExit("error: PyTorch is needed (Debian: apt-get install python3-torch)")
    if args.parity_case:
        parity_case(args.parity_case)
        return
    if not args.checkpoint or not args.out:
        parser.error("CHECKPOINT and OUT are required")
    if not args.class_name:
        parser.error("--class is required")
    if not (args.scale > 0 and math.isfinite(args.scale)):
        parser.error("--scale must be positive")
    convert(args)


if __name__ == "__main__":
    sys.exit(main())
