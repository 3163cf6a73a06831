"""The model and training step of examples/bench_train.rs in PyTorch (same sizes, same batch,
same threads): encoder MLP (Linear-LayerNorm-GELU x2, Linear), consistency function with
skip/out parameterization and sinusoidal t-embedding, MLP/CNN/U-Net backbones, Algorithm 1 loss,
Adam with lr 1e-3 (backbone) and 1e-5 (encoder). Usage: python bench_train.py THREADS"""
import math, sys, time
import torch
from torch import nn
import torch.nn.functional as Fn

torch.set_num_threads(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
BATCH, TRAIN_STEPS = 256, 15
SMIN, SMAX, SD = 0.002, 2.0, 1.0
D, ZD, TE = 64, 64, 64
IN = 3 + TE + ZD

class Encoder(nn.Module):
    def __init__(s):
        super().__init__()
        s.layers = nn.ModuleList([nn.Sequential(nn.Linear(D if i == 0 else 256, 256), nn.LayerNorm(256), nn.GELU()) for i in range(2)])
        s.out = nn.Linear(256, ZD)
    def forward(s, h):
        for l in s.layers: h = l(h)
        return s.out(h)

class Block(nn.Module):
    def __init__(s, w):
        super().__init__(); s.norm, s.fc1, s.fc2 = nn.LayerNorm(w), nn.Linear(w, w), nn.Linear(w, w)
    def forward(s, x): return x + s.fc2(Fn.gelu(s.fc1(s.norm(x))))

class Mlp(nn.Module):
    def __init__(s, w=552, blocks=3):
        super().__init__()
        s.input, s.blocks = nn.Linear(IN, w), nn.ModuleList([Block(w) for _ in range(blocks)])
        s.norm, s.out = nn.LayerNorm(w), nn.Linear(w, 3)
    def forward(s, x):
        h = s.input(x)
        for b in s.blocks: h = b(h)
        return s.out(Fn.gelu(s.norm(h)))

class ResConv(nn.Module):
    def __init__(s, c):
        super().__init__(); s.conv1, s.conv2 = nn.Conv1d(c, c, 3, padding=1), nn.Conv1d(c, c, 3, padding=1)
    def forward(s, x): return x + s.conv2(Fn.gelu(s.conv1(Fn.gelu(x))))

class Head(nn.Module):
    def __init__(s, flat, w):
        super().__init__(); s.hidden, s.out = nn.Linear(flat, w), nn.Linear(w, 3)
    def forward(s, x): return s.out(Fn.gelu(s.hidden(Fn.gelu(x).flatten(1))))

class Cnn(nn.Module):
    def __init__(s, c=128, length=16, blocks=4, head=576):
        super().__init__(); s.c, s.l = c, length
        s.lift, s.blocks, s.head = nn.Linear(IN, c * length), nn.ModuleList([ResConv(c) for _ in range(blocks)]), Head(c * length, head)
    def forward(s, x):
        h = s.lift(x).view(-1, s.c, s.l)
        for b in s.blocks: h = b(h)
        return s.head(h)

class Unet(nn.Module):
    def __init__(s, c=64, length=32, levels=2, head=320):
        super().__init__(); s.c, s.l = c, length
        ch = lambda i: c << i
        s.lift = nn.Linear(IN, c * length)
        s.dblock = nn.ModuleList([ResConv(ch(i)) for i in range(levels)])
        s.down = nn.ModuleList([nn.Conv1d(ch(i), ch(i + 1), 3, stride=2, padding=1) for i in range(levels)])
        s.mid = ResConv(ch(levels))
        s.up = nn.ModuleList([nn.ConvTranspose1d(ch(i + 1), ch(i), 2, stride=2) for i in range(levels)])
        s.fuse = nn.ModuleList([nn.Conv1d(2 * ch(i), ch(i), 3, padding=1) for i in range(levels)])
        s.ublock = nn.ModuleList([ResConv(ch(i)) for i in range(levels)])
        s.head = Head(c * length, head)
    def forward(s, x):
        h, skips = s.lift(x).view(-1, s.c, s.l), []
        for b, d in zip(s.dblock, s.down):
            k = b(h); h = d(k); skips.append(k)
        h = s.mid(h)
        for i in reversed(range(len(s.up))):
            h = s.ublock[i](s.fuse[i](torch.cat([s.up[i](h), skips[i]], 1)))
        return s.head(h)

class Consistency(nn.Module):
    def __init__(s, net):
        super().__init__(); s.net = net
        s.register_buffer("freqs", torch.exp(torch.arange(TE // 2) * (-math.log(10000.0) / (TE // 2))))
    def forward(s, x, sigma, z):
        t = torch.log(sigma / SMAX) / math.log(SMIN / SMAX)
        arg = (t * 1000.0) * s.freqs[None]
        sh = sigma - SMIN; sh2 = sh * sh
        c_skip = 1.0 - sh2 / (sh2 + SD * SD)
        scale = torch.rsqrt(sigma * sigma + SD * SD)
        c_out = sh * scale * SD
        return c_skip * x + c_out * s.net(torch.cat([x * scale, torch.sin(arg), torch.cos(arg), z], 1))

def karras(n, rho=7.0):
    a, b = SMAX ** (1 / rho), SMIN ** (1 / rho)
    return [(a + i / (n - 1) * (b - a)) ** rho for i in range(n)] if n > 1 else [SMAX]

def predict(enc, f, h, steps):
    with torch.no_grad():
        z = enc(h); n = h.shape[0]
        sig = karras(steps + 1)[:steps]
        x = torch.randn(n, 3) * sig[0]
        for i, s in enumerate(sig):
            fused = f(x, torch.full((n, 1), s), z)[None].mean(0)
            if i + 1 < len(sig): x = fused + torch.randn(n, 3) * sig[i + 1]
        return fused

for name, net in [("mlp", Mlp()), ("cnn", Cnn()), ("unet", Unet())]:
    enc, f = Encoder(), Consistency(net)
    print(f"bench {name} params {sum(p.numel() for p in enc.parameters()) + sum(p.numel() for p in f.parameters())}")
    opt = torch.optim.Adam([{"params": f.parameters(), "lr": 1e-3}, {"params": enc.parameters(), "lr": 1e-5}])
    h, x0 = torch.randn(BATCH, D), torch.randn(BATCH, 3)
    def step():
        z = enc(h)
        sigma = torch.rand(2 * BATCH, 1) * (SMAX - SMIN) + SMIN
        x2 = torch.cat([x0, x0])
        pred = f(x2 + torch.randn(2 * BATCH, 3) * sigma, sigma, torch.cat([z, z]))
        f1, f2 = pred[:BATCH], pred[BATCH:]
        loss = (((f1 - f2) ** 2).sum(1) + ((f1 - x0) ** 2).sum(1) + ((f2 - x0) ** 2).sum(1)).mean()
        opt.zero_grad(); loss.backward(); opt.step()
    for _ in range(3): step()
    t = time.perf_counter()
    for _ in range(TRAIN_STEPS): step()
    print(f"bench {name} train_steps_per_s {TRAIN_STEPS / (time.perf_counter() - t):.3f}")
    for batch, reps in [(1, 50), (1024, 5)]:
        hb = torch.randn(batch, D)
        for steps in [1, 2]:
            predict(enc, f, hb, steps)
            t = time.perf_counter()
            for _ in range(reps): predict(enc, f, hb, steps)
            print(f"bench {name} infer_b{batch}_s{steps}_us_per_sample {(time.perf_counter() - t) * 1e6 / (reps * batch):.3f}")
