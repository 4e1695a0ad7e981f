#!/usr/bin/env python3
"""Times the official HiVT forward (PyTorch, Python) on the scenes model_bench writes.

The official model code is not part of this repository; fetch it first:

    git clone https://github.com/ZikangZhou/HiVT /tmp/HiVT
    git -C /tmp/HiVT checkout 6876656ce7671982ebdc29113aaaa028c2931518
    build/model-rel/bench/model/model_bench --dump_scenes=/tmp/hivt_scenes
    HIVT_BENCH_THREADS=1 /usr/bin/python3 bench/model/official_forward.py \
        --hivt /tmp/HiVT --scenes /tmp/hivt_scenes

Threads are pinned as model_bench pins them, from the same HIVT_BENCH_THREADS=N (required; the
script refuses to run without it): N intra-op threads (torch.set_num_threads), OMP_NUM_THREADS=N
and OPENBLAS_NUM_THREADS=1, the BLAS single-threaded under the intra-op threads as our model runs
it (src/model/threads.h). An OMP_NUM_THREADS or OPENBLAS_NUM_THREADS already set to another value
is refused rather than overridden. The values in effect are printed first.

Debian has no PyTorch Geometric package, so this script installs small stand-ins for the parts
the official forward uses (MessagePassing.propagate with PyG's argument rules and sum
aggregation, utils.softmax, utils.subgraph, Data, Batch.from_data_list) and for
pytorch_lightning / torchmetrics (no parameters). They do less bookkeeping than PyG itself, so
the times here are a lower bound for the official forward. Weights are random (timing only).
"""
import argparse
import ctypes
import glob
import inspect
import os
import sys
import time
import types

# torch is imported in main(), after pin_threads(): OpenBLAS and OpenMP read their thread counts
# from the environment when they load.
torch = None

THREADS_VARIABLE = "HIVT_BENCH_THREADS"


def pin_threads():
    """The intra-op thread count from HIVT_BENCH_THREADS, with the BLAS and OpenMP variables set
    to match before torch loads; exits when it is missing or contradicted."""
    value = os.environ.get(THREADS_VARIABLE, "")
    if not value.isdigit() or int(value) < 1:
        sys.exit(f"official_forward.py: set {THREADS_VARIABLE}=N (N >= 1 intra-op threads, the same "
                 f"value model_bench runs with); refusing to time an unpinned forward")
    threads = int(value)
    wanted = {"OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": "1"}
    for name, pinned in wanted.items():
        given = os.environ.get(name)
        if given is not None and given != pinned:
            sys.exit(f"official_forward.py: {name}={given} contradicts {THREADS_VARIABLE}={threads} "
                     f"(which pins {name}={pinned}); unset it")
        os.environ[name] = pinned
    return threads


def openblas_threads():
    """OpenBLAS's thread count as the loaded library reports it, or None without OpenBLAS. The
    library is found in /proc/self/maps: torch's extension loads it privately, out of dlsym's
    global reach."""
    with open("/proc/self/maps") as maps:
        paths = sorted({line.split()[-1] for line in maps if "blas" in line and "/" in line})
    for path in paths:
        try:
            return ctypes.CDLL(path).openblas_get_num_threads()
        except (AttributeError, OSError):
            continue
    return None


def install_stand_ins():
    pl = types.ModuleType("pytorch_lightning")

    class LightningModule(torch.nn.Module):
        def save_hyperparameters(self, *args, **kwargs):
            pass

        @property
        def device(self):
            return next(self.parameters()).device

    pl.LightningModule = LightningModule
    sys.modules["pytorch_lightning"] = pl

    tm = types.ModuleType("torchmetrics")

    class Metric(torch.nn.Module):
        def __init__(self, *args, **kwargs):
            super().__init__()

        def add_state(self, name, default, **kwargs):
            setattr(self, name, default)

    tm.Metric = Metric
    sys.modules["torchmetrics"] = tm

    pyg = types.ModuleType("torch_geometric")
    data_mod = types.ModuleType("torch_geometric.data")
    nn_mod = types.ModuleType("torch_geometric.nn")
    conv_mod = types.ModuleType("torch_geometric.nn.conv")
    typing_mod = types.ModuleType("torch_geometric.typing")
    utils_mod = types.ModuleType("torch_geometric.utils")

    class Data:
        def __init__(self, **kwargs):
            for key, value in kwargs.items():
                setattr(self, key, value)

        def __getitem__(self, key):
            return getattr(self, key, None)

        def __setitem__(self, key, value):
            setattr(self, key, value)

        def __getattr__(self, key):
            if key == "num_nodes":
                return self.__dict__["x"].size(0)
            return None

    class Batch(Data):
        @staticmethod
        def from_data_list(data_list):
            xs, edges, attrs, offset = [], [], [], 0
            for data in data_list:
                xs.append(data.x)
                edges.append(data.edge_index + offset)
                attrs.append(data.edge_attr)
                offset += data.num_nodes
            return Batch(x=torch.cat(xs), edge_index=torch.cat(edges, dim=1),
                         edge_attr=torch.cat(attrs), num_nodes=offset)

    def softmax(src, index, ptr=None, num_nodes=None, dim=0):
        num_nodes = int(index.max()) + 1 if num_nodes is None else num_nodes
        size = list(src.shape)
        size[0] = num_nodes
        expanded = index.view(-1, *([1] * (src.dim() - 1))).expand_as(src)
        src_max = src.new_zeros(size).scatter_reduce_(0, expanded, src, "amax", include_self=False)
        out = (src - src_max.index_select(0, index)).exp()
        out_sum = src.new_zeros(size).index_add_(0, index, out) + 1e-16
        return out / out_sum.index_select(0, index)

    def subgraph(subset, edge_index, edge_attr=None, **kwargs):
        mask = subset[edge_index[0]] & subset[edge_index[1]]
        return edge_index[:, mask], None if edge_attr is None else edge_attr[mask]

    class MessagePassing(torch.nn.Module):
        def __init__(self, aggr="add", node_dim=0, **kwargs):
            super().__init__()
            self._message_args = list(inspect.signature(self.message).parameters)
            self._update_args = list(inspect.signature(self.update).parameters)[1:]

        def propagate(self, edge_index, size=None, **kwargs):
            size_i = None
            for arg in self._message_args:
                if arg.endswith("_i") and arg != "size_i":
                    value = kwargs[arg[:-2]]
                    size_i = (value[1] if isinstance(value, tuple) else value).size(0)
            args = {}
            for arg in self._message_args:
                if arg == "edge_index":
                    args[arg] = edge_index
                elif arg == "index":
                    args[arg] = edge_index[1]
                elif arg == "ptr":
                    args[arg] = None
                elif arg == "size_i":
                    args[arg] = size_i
                elif arg.endswith("_i") or arg.endswith("_j"):
                    value = kwargs[arg[:-2]]
                    side = 1 if arg.endswith("_i") else 0
                    if isinstance(value, tuple):
                        value = value[side]
                    args[arg] = value.index_select(0, edge_index[side])
                else:
                    args[arg] = kwargs[arg]
            messages = self.message(**args)
            out = messages.new_zeros((size_i,) + tuple(messages.shape[1:]))
            out.index_add_(0, edge_index[1], messages)
            return self.update(out, **{arg: kwargs[arg] for arg in self._update_args})

        def message(self, x_j):
            return x_j

        def update(self, inputs):
            return inputs

    data_mod.Data, data_mod.Batch = Data, Batch
    conv_mod.MessagePassing = MessagePassing
    nn_mod.conv = conv_mod
    typing_mod.Adj = typing_mod.OptTensor = typing_mod.Size = object
    utils_mod.softmax, utils_mod.subgraph = softmax, subgraph
    pyg.data, pyg.nn, pyg.typing, pyg.utils = data_mod, nn_mod, typing_mod, utils_mod
    for name, module in {"torch_geometric": pyg, "torch_geometric.data": data_mod,
                         "torch_geometric.nn": nn_mod, "torch_geometric.nn.conv": conv_mod,
                         "torch_geometric.typing": typing_mod,
                         "torch_geometric.utils": utils_mod}.items():
        sys.modules[name] = module


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hivt", required=True, help="checkout of ZikangZhou/HiVT")
    parser.add_argument("--scenes", required=True, help="directory from model_bench --dump_scenes")
    parser.add_argument("--min_seconds", type=float, default=2.0)
    args = parser.parse_args()
    threads = pin_threads()
    global torch
    import torch
    torch.set_num_threads(threads)
    if torch.get_num_threads() != threads:
        sys.exit(f"official_forward.py: torch runs {torch.get_num_threads()} intra-op threads, not "
                 f"{threads}")
    install_stand_ins()
    sys.path.insert(0, args.hivt)
    from models.hivt import HiVT
    from utils import TemporalData

    configs = {"hivt64_20_30": dict(historical_steps=20, future_steps=30, embed_dim=64, parallel=False),
               "hivt128_50_60": dict(historical_steps=50, future_steps=60, embed_dim=128, parallel=True)}
    print(f"torch {torch.__version__}, BLAS: {torch.__config__.show().count('BLAS')} mentions")
    print(f"threads pinned: {THREADS_VARIABLE}={threads} -> torch.get_num_threads()="
          f"{torch.get_num_threads()} OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']} "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']} "
          f"openblas_get_num_threads()={openblas_threads()}")
    for path in sorted(glob.glob(os.path.join(args.scenes, "*.pt"))):
        name = os.path.basename(path)[:-3]
        model_name = next(key for key in configs if name.startswith(key))
        torch.manual_seed(0)
        model = HiVT(num_modes=6, rotate=True, node_dim=2, edge_dim=2, num_heads=8, dropout=0.1,
                     num_temporal_layers=4, num_global_layers=3, local_radius=50, lr=5e-4,
                     weight_decay=1e-4, T_max=64, **configs[model_name]).eval()
        tensors = torch.load(path)
        tensors["bos_mask"] = tensors["bos_mask"].t().contiguous().t()  # see the fixture README
        num_nodes = tensors["x"].size(0)
        times = []
        with torch.no_grad():
            while sum(times) < args.min_seconds or len(times) < 3:
                data = TemporalData(num_nodes=num_nodes, **{k: v for k, v in tensors.items() if k != "ptr"})
                start = time.perf_counter()
                model(data)
                times.append(time.perf_counter() - start)
        times = sorted(times[1:])
        print(f"official {name} threads={threads}: median {1e3 * times[len(times) // 2]:.1f} ms "
              f"over {len(times)} runs")


if __name__ == "__main__":
    main()
