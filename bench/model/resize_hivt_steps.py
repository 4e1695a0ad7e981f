#!/usr/bin/env python3
"""Writes an official-format HiVT weights.pt for other history / future lengths, for timing only.

The fixtures have HiVT-64 only in the Argoverse 1 shape (20 history, 30 future steps); serving
takes Argoverse 2 scenes (50 / 60). Only eight tensors depend on the step counts (the temporal
encoder's BOS, padding and position tokens and its causal mask, and the decoder's last loc / scale
layers); this script keeps every other tensor and fills those to the new lengths by repeating the
source rows along time. The result is as untrained as its source: use it to measure speed, never
accuracy.

    /usr/bin/python3 bench/model/resize_hivt_steps.py \
        --weights ../shared/fixtures/hivt/a_hivt64_av1_single/weights.pt \
        --historical-steps 50 --future-steps 60 --out build/hivt64_av2_timing.pt
"""
import argparse

import torch


def along_time(tensor, dim, length):
    """Rows of `tensor` along `dim` repeated / cut to `length`, nearest source row per target."""
    source = tensor.shape[dim]
    index = torch.tensor([i * source // length for i in range(length)], dtype=torch.long)
    return tensor.index_select(dim, index).contiguous()


def causal_mask(length):
    """The temporal encoder's mask: 0 where a step may attend, -inf above the diagonal."""
    allowed = torch.tril(torch.ones(length, length, dtype=torch.bool))
    return torch.zeros(length, length).masked_fill(~allowed, float("-inf"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", required=True)
    parser.add_argument("--historical-steps", type=int, required=True)
    parser.add_argument("--future-steps", type=int, required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    h, f = args.historical_steps, args.future_steps

    state = torch.load(args.weights)
    resized = {}
    for key, tensor in state.items():
        if key == "local_encoder.aa_encoder.bos_token":
            tensor = along_time(tensor, 0, h)
        elif key == "local_encoder.temporal_encoder.padding_token":
            tensor = along_time(tensor, 0, h)
        elif key == "local_encoder.temporal_encoder.pos_embed":
            tensor = along_time(tensor, 0, h + 1)
        elif key == "local_encoder.temporal_encoder.attn_mask":
            tensor = causal_mask(h + 1)
        elif key in ("decoder.loc.3.weight", "decoder.loc.3.bias",
                     "decoder.scale.3.weight", "decoder.scale.3.bias"):
            # Rows are (step, xy) pairs: repeat whole steps so x stays x and y stays y.
            steps = tensor.reshape(tensor.shape[0] // 2, 2, *tensor.shape[1:])
            tensor = along_time(steps, 0, f).reshape(f * 2, *tensor.shape[1:])
        resized[key] = tensor
    torch.save(resized, args.out)
    print(f"{args.out}: {len(resized)} tensors, {h} history / {f} future steps")


if __name__ == "__main__":
    main()
