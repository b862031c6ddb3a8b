#!/usr/bin/env python3
"""Mutated-input campaign against the `racer` binary (the exit-code contract of
apps/include/racer/apps/command.h).

Generates cases with a fixed seed from the repository's own inputs (config/ tracks,
quadrotors, cameras, problems, planner.yaml; datasets/sample; depth PNG/TIFF written here) and
mutates YAML values, bytes, list lines, files (FIFO, /dev/zero, directories, missing) and
command-line options. Each case runs `racer` with a timeout and is classified:

  signal      killed by a signal (abort, segfault, sanitizer)
  hang        still running at the timeout
  bad-exit    exit code other than 0 / 1 / 2
  non-finite  NaN / Infinity in the JSON, or "non_finite_fields" (values reported as null)
  bad-json    exit 0 but stdout is not one JSON object
  multi-line  exit 2 whose stderr is not exactly one line starting "error: "
  unnamed     exit 2 whose message names neither a file of the case nor an option
  internal    exit 1 with "internal error" (the input was at fault, or a bug)

Usage:
  scripts/mutate_inputs.py [--racer build/bin/racer] [--commands traj,plan,detect,replay]
                           [--cases N] [--seed 15] [--timeout 20] [--jobs 2] [--out DIR]
Prints a table per command and writes DIR/findings.json (the first cases of every class with
their command lines; the case files are kept under DIR/cases/).
"""
import argparse
import concurrent.futures
import copy
import json
import math
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, "config")
SAMPLE = os.path.join(ROOT, "datasets", "sample")

# Values that break parsers and arithmetic: overflow, underflow, NaN, wrong types, limits.
INTERESTING = [0, -1, 1, 2, -0.0, 1e308, -1e308, 1e300, 1e-300, -1e-300, 1e100, 2147483647,
               2147483648, -2147483648, 100000000, ".nan", ".inf", "-.inf", "nan", "inf", "",
               "abc", "\u00e9t\u00e9", None, True, [], {}, [1e308, 1e308, 1e308],
               [0, 0, 0], [1, 2], [1e-300, 0, 0], "all", "off", 0.5, 1e6, -1e6, 3.0]
OPTION_VALUES = ["inf", "-inf", "nan", "-1", "0", "1e300", "1e-300", "abc", "", "2147483648",
                 "100000", "1e-6", "0.5", "1..2", "0..2147483647", "1..100000", "3..1", "-5..2",
                 "/dev/zero", "/nonexistent/x", "1e308"]


def fmt_yaml(obj):
    return yaml.safe_dump(obj, default_flow_style=None, allow_unicode=True, sort_keys=False)


def leaves(obj, path=()):
    """All (path, value) pairs of a YAML tree, inner nodes included."""
    out = [(path, obj)]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += leaves(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += leaves(v, path + (i,))
    return out


def set_path(obj, path, value, delete=False):
    if not path:
        return value
    node = obj
    for p in path[:-1]:
        node = node[p]
    if delete:
        if isinstance(node, dict):
            node.pop(path[-1], None)
        elif isinstance(node, list) and path[-1] < len(node):
            node.pop(path[-1])
    else:
        node[path[-1]] = value
    return obj


def mutate_yaml_text(rng, text):
    """One to three structural mutations of a YAML document, or a byte-level one."""
    kind = rng.random()
    if kind < 0.15:
        return mutate_bytes(rng, text.encode()).decode("latin-1")  # not UTF-8 any more
    try:
        obj = yaml.safe_load(text)
    except yaml.YAMLError:
        obj = None
    if not isinstance(obj, (dict, list)):
        return text + "\n" + rng.choice(["x: [", "{", "- 1\n", "a: 1\na: 2\n"])
    for _ in range(rng.randint(1, 3)):
        cands = leaves(obj)[1:]
        if not cands:
            break
        path, value = rng.choice(cands)
        r = rng.random()
        if r < 0.6:
            new = copy.deepcopy(rng.choice(INTERESTING))
            if isinstance(value, list) and value and rng.random() < 0.5:
                new = [copy.deepcopy(rng.choice(INTERESTING)) for _ in value]
            obj = set_path(obj, path, new)
        elif r < 0.75:
            obj = set_path(obj, path, None, delete=True)
        elif r < 0.85 and isinstance(value, (int, float)) and not isinstance(value, bool):
            obj = set_path(obj, path, value * rng.choice([1e6, -1, 1e-6, 1e300, 0]))
        elif r < 0.92 and isinstance(value, list):
            obj = set_path(obj, path, value * rng.choice([0, 2, 1000]))
        else:
            obj = set_path(obj, path, rng.choice(["\udcff", "g\u00fc", "x" * 5000]))
    out = fmt_yaml(obj)
    if rng.random() < 0.1 and isinstance(obj, dict) and obj:  # duplicate a top-level key
        k = rng.choice(list(obj))
        out += fmt_yaml({k: rng.choice(INTERESTING)})
    return out


def mutate_bytes(rng, data):
    data = bytearray(data)
    r = rng.random()
    if not data:
        return bytes(rng.getrandbits(8) for _ in range(16))
    if r < 0.3:
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] = rng.getrandbits(8)
    elif r < 0.5:
        data = data[: rng.randrange(len(data))]
    elif r < 0.7:
        pos = rng.randrange(len(data))
        data[pos:pos] = rng.choice([b"\xff\xfe", b"\x00", b"\xc0\xaf", b"\xed\xa0\x80",
                                    b"\n", b"\r\n", b" " * 100])
    elif r < 0.85:
        pos = rng.randrange(len(data))
        data[pos:pos] = data[pos: pos + rng.randint(1, 200)] * rng.randint(2, 50)
    else:
        pos = rng.randrange(len(data))
        data[pos: pos + 4] = struct.pack(">I", rng.choice([0, 1, 0xFFFFFFFF, 0x7FFFFFFF, 8192,
                                                           100000, 65536]))
    return bytes(data)


def png16(w, h, value=1000, chunks=b""):
    raw = b"".join(b"\x00" + struct.pack(">H", value) * w for _ in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))
            + chunks + chunk(b"IDAT", zlib.compress(raw, 1)) + chunk(b"IEND", b""))


def png_header_only(w, h):
    d = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + d +
            struct.pack(">I", zlib.crc32(b"IHDR" + d) & 0xFFFFFFFF))


def tiff_float(w, h, values):
    pix = b"".join(struct.pack("<f", values[i % len(values)]) for i in range(w * h))
    entries = [(256, 3, w), (257, 3, h), (258, 3, 32), (259, 3, 1), (262, 3, 1), (273, 4, 0),
               (277, 3, 1), (278, 3, h), (279, 4, len(pix)), (339, 3, 3)]
    data_off = 8 + 2 + 12 * len(entries) + 4
    out = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", len(entries))
    for tag, typ, val in entries:
        if tag == 273:
            val = data_off
        out += struct.pack("<HHI", tag, typ, 1)
        out += struct.pack("<HH", val, 0) if typ == 3 else struct.pack("<I", val)
    return out + struct.pack("<I", 0) + pix


class Case:
    def __init__(self, command, args, files, note):
        self.command, self.args, self.files, self.note = command, args, files, note


class Generator:
    """Builds cases in a scratch directory; every case gets its own sub-directory."""

    def __init__(self, rng, scratch):
        self.rng = rng
        self.scratch = scratch
        self.n = 0
        self.read = lambda p: open(p, encoding="utf-8").read()
        self.tracks = [os.path.join(CONFIG, "tracks", f) for f in
                       ("default.yaml", "moving_gate.yaml", "sample.yaml", "split_s.yaml")]
        self.quads = [os.path.join(CONFIG, "quadrotors", f) for f in
                      ("racer.yaml", "split_s_quadrotor.yaml")]
        self.camera = os.path.join(CONFIG, "cameras", "d435_640x480.yaml")
        self.traj_base = [
            "head: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\ntail: [[3, 1, 0], [0, 0, 0], [0, 0, 0]]\n"
            "waypoints: [[1, 0, 0], [2, 1, 0]]\ndurations: [1.0, 1.0, 1.5]\n",
            "head: [[0, 0, 1], [1, 0, 0], [0, 0, 0]]\ntail: [[4, 2, 1], [0, 0, 0], [0, 0, 0]]\n"
            "waypoints: [[1, 0, 1], [2, 1, 1], [3, 2, 1]]\ntotal_time: 4.0\npieces: 4\n"]

    def case_dir(self):
        self.n += 1
        d = os.path.join(self.scratch, "cases", "%05d" % self.n)
        os.makedirs(d)
        return d

    def special_file(self, d, name):
        """A path that is not a usable file: FIFO, device, directory, missing, unreadable."""
        kind = self.rng.choice(["fifo", "devzero", "dir", "missing", "empty", "unreadable"])
        p = os.path.join(d, name)
        if kind == "fifo":
            os.mkfifo(p)
        elif kind == "devzero":
            p = "/dev/zero"
        elif kind == "dir":
            os.makedirs(p)
        elif kind == "empty":
            open(p, "w").close()
        elif kind == "unreadable":
            open(p, "w").write("a: 1\n")
            os.chmod(p, 0)
        return p, kind

    def maybe_special(self, d, name, text, prob=0.08):
        if self.rng.random() < prob:
            return self.special_file(d, name)
        p = os.path.join(d, name)
        with open(p, "w", encoding="utf-8", errors="surrogateescape") as f:
            f.write(text)
        return p, "text"

    def mutate_options(self, args, options):
        """Replace or add one option value, or add an unknown option / drop a value."""
        r = self.rng.random()
        args = list(args)
        if r < 0.7:
            opt = self.rng.choice(options)
            val = self.rng.choice(OPTION_VALUES)
            if opt in args:
                i = args.index(opt)
                if i + 1 < len(args):
                    args[i + 1] = val
            else:
                args += [opt, val]
        elif r < 0.85:
            args += [self.rng.choice(["--no-such", "--grab_timeout", "-x", "--"])]
        else:
            args += [self.rng.choice(options)]  # option without its value
        return args

    # --- per command -------------------------------------------------------------------

    def traj(self):
        d = self.case_dir()
        text = self.rng.choice(self.traj_base)
        if self.rng.random() < 0.9:
            text = mutate_yaml_text(self.rng, text)
        p, kind = self.maybe_special(d, "traj.yaml", text)
        args = ["traj", p]
        if self.rng.random() < 0.05:
            args = self.mutate_options(args, ["--help-all", "--x"])
        return Case("traj", args, [p], kind)

    def plan(self):
        d = self.case_dir()
        problem = yaml.safe_load(self.read(os.path.join(CONFIG, "problems", self.rng.choice(
            ["split_s_replan.yaml", "split_s_global.yaml"]))))
        track_text = self.read(self.rng.choice(self.tracks))
        quad_text = self.read(self.rng.choice(self.quads))
        target = self.rng.choice(["problem", "track", "quadrotor", "planner", "planner"])
        if target == "track":
            track_text = mutate_yaml_text(self.rng, track_text)
        elif target == "quadrotor":
            quad_text = mutate_yaml_text(self.rng, quad_text)
        elif target == "planner":
            key = self.rng.choice(["horizon", "topology_offset", "threads", "max_iterations",
                                   "validation_samples_per_piece", "samples_per_piece",
                                   "pieces_per_segment", "time_weight", "speed_max",
                                   "floor_height", "initial_speed_factors", "gap_sample_range",
                                   "limit_margin", "obstacle_margin", "evaluation_threads",
                                   "obstacle_clearance", "jerk_continuity_weight"])
            problem.setdefault("planner", {})[key] = copy.deepcopy(
                self.rng.choice(INTERESTING))
        track, _ = self.maybe_special(d, "track.yaml", track_text, 0.05)
        quad, _ = self.maybe_special(d, "quadrotor.yaml", quad_text, 0.05)
        problem["track"] = track
        problem["quadrotor"] = quad
        text = fmt_yaml(problem)
        if target == "problem":
            text = mutate_yaml_text(self.rng, text)
        p, kind = self.maybe_special(d, "problem.yaml", text, 0.05)
        return Case("plan", ["plan", p], [p, track, quad], target)

    def depth_image(self, d, w, h):
        """A depth file (PNG / TIFF, valid, mutated or adversarial) of about w x h."""
        r = self.rng.random()
        sample_png = os.path.join(SAMPLE, "depth", "0.000000.png")
        if r < 0.3:
            data = mutate_bytes(self.rng, open(sample_png, "rb").read())
            name, note = "depth.png", "mutated png"
        elif r < 0.45:
            data = png_header_only(self.rng.choice([8192, 100000, 0, w]),
                                   self.rng.choice([8192, 100000, 0, h]))
            name, note = "depth.png", "png header"
        elif r < 0.55:
            big = struct.pack(">I", 0x7FFFFFF0) + b"tEXt" + b"x" * 64
            data = png16(w, h, chunks=big)
            name, note = "depth.png", "png huge chunk"
        elif r < 0.75:
            vals = self.rng.choice([[1.5], [float("nan"), 2.0], [float("inf"), 1.0],
                                    [-1.0, 3.0], [1e38, 1.0], [float("-inf")]])
            data = tiff_float(w, h, vals)
            if self.rng.random() < 0.3:
                data = mutate_bytes(self.rng, data)
            name, note = "depth.tiff", "float tiff"
        elif r < 0.85:
            p, kind = self.special_file(d, "depth.png")
            return p, kind
        else:
            data = open(sample_png, "rb").read()
            name, note = "depth.png", "sample png"
        p = os.path.join(d, name)
        open(p, "wb").write(data)
        return p, note

    def detect(self):
        d = self.case_dir()
        cam_text = self.read(os.path.join(SAMPLE, "camera.yaml"))
        r = self.rng.random()
        if r < 0.4:
            cam_text = mutate_yaml_text(self.rng, cam_text)
        cam, _ = self.maybe_special(d, "camera.yaml", cam_text, 0.05)
        img, note = self.depth_image(d, 640, 480)
        args = ["detect", img, "--camera", cam]
        if self.rng.random() < 0.3:
            pose = ["0", "0", "1", "1", "0", "0", "0"]
            i = self.rng.randrange(7)
            pose[i] = self.rng.choice(["1e300", "-1e300", "nan", "inf", "0", "1e-300", "abc"])
            if self.rng.random() < 0.3:
                pose = pose[: self.rng.randrange(7)]
            args += ["--pose"] + pose
        if self.rng.random() < 0.2:
            args += ["--allow-nan"]
        if self.rng.random() < 0.1:
            args = self.mutate_options(args, ["--pose", "--camera"])
        return Case("detect", args, [img, cam], note)

    def dataset(self, d, frames=3):
        """A small TUM dataset (first `frames` sample frames) with one part mutated."""
        ds = os.path.join(d, "ds")
        os.makedirs(os.path.join(ds, "depth"))
        lines = [l for l in self.read(os.path.join(SAMPLE, "depth.txt")).splitlines()
                 if l and not l.startswith("#")][:frames]
        for l in lines:
            name = l.split()[1]
            shutil.copy(os.path.join(SAMPLE, name), os.path.join(ds, name))
        gt = self.read(os.path.join(SAMPLE, "groundtruth.txt")).splitlines()
        t_end = float(lines[-1].split()[0]) + 0.2
        gt = [l for l in gt if l.startswith("#") or (l and float(l.split()[0]) <= t_end)]
        cam = self.read(os.path.join(SAMPLE, "camera.yaml"))
        track = self.read(os.path.join(SAMPLE, "track.yaml"))
        target = self.rng.choice(["depth.txt", "groundtruth.txt", "camera", "track", "frame",
                                  "options"])
        note = target
        if target == "depth.txt":
            i = self.rng.randrange(len(lines))
            t, name = lines[i].split()
            lines[i] = self.rng.choice([
                "nan " + name, "inf " + name, "1e300 " + name, "-1 " + name,
                t + " depth/g\udcff\udcfe.png", t + " /dev/zero", t + " depth", t + " " + "a" * 5000,
                t + " " + name + " extra", t, "1e-300 " + name])
        elif target == "groundtruth.txt":
            body = [k for k, l in enumerate(gt) if not l.startswith("#")]
            k = self.rng.choice(body)
            f = gt[k].split()
            f[self.rng.randrange(8)] = self.rng.choice(["nan", "inf", "1e308", "-1e308", "1e300",
                                                         "0", "abc", "g\udcff"])
            gt[k] = " ".join(f)
        elif target == "camera":
            cam = mutate_yaml_text(self.rng, cam)
        elif target == "track":
            track = mutate_yaml_text(self.rng, track)
        elif target == "frame":
            name = lines[self.rng.randrange(len(lines))].split()[1]
            p = os.path.join(ds, name)
            r = self.rng.random()
            if r < 0.4:
                open(p, "wb").write(mutate_bytes(self.rng, open(p, "rb").read()))
            elif r < 0.7:
                os.remove(p)
                img, note2 = self.depth_image(d, 640, 480)
                if os.path.exists(img) and not os.path.isdir(img):
                    try:
                        os.symlink(img, p)
                    except OSError:
                        pass
                note = "frame " + note2
            else:
                open(p, "wb").write(png_header_only(8192, 8192))
                note = "frame 8192 header"
        write = lambda name, text: open(os.path.join(ds, name), "w", encoding="utf-8",
                                        errors="surrogateescape").write(text)
        write("depth.txt", "# timestamp filename\n" + "\n".join(lines) + "\n")
        write("groundtruth.txt", "\n".join(gt) + "\n")
        write("camera.yaml", cam)
        write("track.yaml", track)
        if self.rng.random() < 0.05:  # a list that is not a regular file
            which = self.rng.choice(["depth.txt", "groundtruth.txt", "camera.yaml"])
            os.remove(os.path.join(ds, which))
            os.mkfifo(os.path.join(ds, which))
            note = which + " fifo"
        return ds, note, target

    def replay(self):
        d = self.case_dir()
        ds, note, target = self.dataset(d)
        out = os.path.join(d, "out")
        args = ["replay", ds, "--out", out]
        if target == "options":
            if self.rng.random() < 0.3:
                blocker = os.path.join(d, "file_not_dir")
                open(blocker, "w").write("x")
                args[3] = self.rng.choice([blocker, "/proc/racer_out", blocker + "/sub"])
                note = "unusable --out"
            else:
                args = self.mutate_options(args, ["--max-pose-gap", "--prior-seed",
                                                  "--progress-every", "--camera", "--track",
                                                  "--quadrotor", "--config-dir"])
        return Case("replay", args, [ds], note)

    def simulate(self):
        d = self.case_dir()
        track_text = self.read(os.path.join(CONFIG, "tracks", "moving_gate.yaml"))
        track_text = track_text.replace("../quadrotors/", os.path.join(CONFIG, "quadrotors") + "/")
        track_text = track_text.replace("../cameras/", os.path.join(CONFIG, "cameras") + "/")
        note = "options"
        if self.rng.random() < 0.4:
            track_text = mutate_yaml_text(self.rng, track_text)
            note = "track"
        track, _ = self.maybe_special(d, "track.yaml", track_text, 0.05)
        args = ["simulate", track, "--timeout", "3", "--known-gates"]
        if note == "options" or self.rng.random() < 0.3:
            args = self.mutate_options(args, ["--seed", "--seeds", "--timeout", "--drop-frames",
                                              "--detection-latency", "--speed-limit",
                                              "--horizon", "--threads", "--obstacle-margin",
                                              "--out"])
        return Case("simulate", args, [track], note)

    def live(self):
        d = self.case_dir()
        ds, note, target = self.dataset(d, frames=2)
        args = ["live", "--device", "replay:" + ds, "--duration", "2", "--no-replan"]
        if target == "options" or self.rng.random() < 0.3:
            args = self.mutate_options(args, ["--duration", "--overload", "--speed",
                                              "--grab-timeout", "--max-pose-gap", "--out",
                                              "--pose"])
            note = "options"
        return Case("live", args, [ds], note)


def non_finite_in(value):
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, dict):
        return "non_finite_fields" in value or any(non_finite_in(v) for v in value.values())
    if isinstance(value, list):
        return any(non_finite_in(v) for v in value)
    return False


def has_non_finite(text):
    """NaN / Infinity numbers (json.loads accepts those tokens) or the racer guard's list."""
    try:
        return non_finite_in(json.loads(text))
    except ValueError:
        return bool(re.search(r"[:\[,]\s*-?(NaN|Infinity)\b", text))


def run_case(racer, case, timeout):
    start = time.time()
    try:
        p = subprocess.run([racer] + case.args, capture_output=True, timeout=timeout,
                           start_new_session=True)
    except subprocess.TimeoutExpired as e:
        return {"class": ["hang"], "code": None, "seconds": timeout,
                "err": (e.stderr or b"")[-300:].decode("utf-8", "replace")}
    out = p.stdout.decode("utf-8", "replace")
    err = p.stderr.decode("utf-8", "replace")
    classes = []
    code = p.returncode
    if code < 0:
        classes.append("signal")
    elif code not in (0, 1, 2):
        classes.append("bad-exit")
    if has_non_finite(out):
        classes.append("non-finite")
    if code == 0:
        try:
            if not isinstance(json.loads(out), dict):
                classes.append("bad-json")
        except ValueError:
            classes.append("bad-json")
    if code == 2:
        lines = err.rstrip("\n").split("\n") if err.strip() else []
        if len(lines) != 1 or not lines[0].startswith("error: "):
            classes.append("multi-line")
        # Named: a file of the case, an argument (option values are file names too), an
        # option, or a positional argument of the usage line.
        names = [os.path.basename(f) for f in case.files] + [a for a in case.args if a] + \
            ["--", "/dev/zero", "subcommand", "INPUT", "DEPTH", "DATASET", "PROBLEM", "TRACK"]
        if lines and not any(n in lines[-1] for n in names):
            classes.append("unnamed")
    if code == 1 and "internal error" in err:
        classes.append("internal")
    return {"class": classes, "code": code, "seconds": round(time.time() - start, 2),
            "err": err[-400:]}


def rerun(args):
    old = json.load(open(args.rerun))["findings"]
    cases = [Case(f["command"], f["args"], [a for a in f["args"] if os.path.exists(a)],
                  f["note"]) for f in old]
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda c: run_case(args.racer, c, args.timeout), cases))
    counts = {}
    for case, res in zip(cases, results):
        for c in res["class"]:
            counts[(case.command, c)] = counts.get((case.command, c), 0) + 1
    for (command, c), n in sorted(counts.items()):
        print("%s %s %d" % (command, c, n))
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--racer", default=os.path.join(ROOT, "build", "bin", "racer"))
    ap.add_argument("--commands", default="traj,plan,detect,replay")
    ap.add_argument("--cases", type=int, default=0,
                    help="cases per command (default: traj 800, plan 300, detect 400, "
                         "replay 200, simulate 60, live 60)")
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None, help="keep case files and findings.json here")
    ap.add_argument("--rerun", default=None,
                    help="re-run the findings of an earlier findings.json (its case files must "
                         "still exist) and print their classes now")
    args = ap.parse_args()
    args.racer = os.path.abspath(args.racer)  # cases run from the scratch directory
    if args.rerun:
        return rerun(args)
    defaults = {"traj": 800, "plan": 300, "detect": 400, "replay": 200, "simulate": 60,
                "live": 60}
    rng = random.Random(args.seed)
    scratch = args.out or tempfile.mkdtemp(prefix="racer_mutate_")
    if os.path.exists(os.path.join(scratch, "cases")):
        subprocess.run(["chmod", "-R", "u+rwx", os.path.join(scratch, "cases")])
        shutil.rmtree(os.path.join(scratch, "cases"))
    os.makedirs(scratch, exist_ok=True)
    os.chdir(scratch)  # a mutated relative --out (e.g. "0.5") is written here, not in the repo
    gen = Generator(rng, scratch)
    env_note = "racer %s, seed %d, timeout %.0f s" % (args.racer, args.seed, args.timeout)
    print("mutate_inputs: " + env_note, file=sys.stderr)
    classes = ["signal", "hang", "bad-exit", "non-finite", "bad-json", "multi-line", "unnamed",
               "internal"]
    table, findings = [], []
    for command in args.commands.split(","):
        n = args.cases or defaults[command]
        cases = [getattr(gen, command)() for _ in range(n)]  # generated in order: reproducible
        counts = {c: 0 for c in classes}
        codes = {0: 0, 1: 0, 2: 0}
        start = time.time()
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            results = list(pool.map(lambda c: run_case(args.racer, c, args.timeout), cases))
        for case, res in zip(cases, results):
            if res["code"] in codes:
                codes[res["code"]] += 1
            for c in res["class"]:
                counts[c] += 1
            if res["class"]:
                findings.append({"command": command, "classes": res["class"], "exit": res["code"],
                                 "args": case.args, "note": case.note, "stderr": res["err"]})
        table.append((command, n, codes, counts, time.time() - start))
        print("mutate_inputs: %s: %d cases in %.0f s" % (command, n, time.time() - start),
              file=sys.stderr)
    header = ["command", "cases", "exit0", "exit1", "exit2"] + classes
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for command, n, codes, counts, _ in table:
        print("| " + " | ".join([command, str(n), str(codes[0]), str(codes[1]), str(codes[2])] +
                                [str(counts[c]) for c in classes]) + " |")
    with open(os.path.join(scratch, "findings.json"), "w") as f:
        json.dump({"settings": env_note, "findings": findings}, f, indent=1)
    print("mutate_inputs: %d findings in %s/findings.json" % (len(findings), scratch),
          file=sys.stderr)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
