#!/usr/bin/env python3
"""Evaluate an EdgeVLN server on real R2R-CE with habitat-lab.

Habitat runs the episodes and computes the metrics; `edgevln serve` only chooses actions,
through its JSON API (docs/serving.md, docs/openapi.yaml): one session per episode, one
`POST /v1/sessions/{id}/step` per observation (RGB as PNG, depth as float32 metres, the
sensor's pose and intrinsics, so the server prunes memory tokens as on the robot).

Needs, on the user's side: habitat-lab with a VLN-CE task registered (VLN-CE's or StreamVLN's
`habitat_extensions`), the Matterport3D scenes and R2R-CE episodes, and numpy. The HTTP side
uses only the standard library. It writes one JSON line per episode with the fields of
`edgevln eval`'s results.jsonl, resumes from an existing --out file and takes the shard as
`edgevln eval` does (--shard i/N, auto or auto/N under Slurm, --shard-by episode | scene).

Habitat is not available where EdgeVLN is built, so the Habitat calls (make_env, the agent
state, get_metrics) are untested; the protocol and the episode loop are tested against the
real server (tests/eval/habitat_client_test.py).

Example:
  edgevln serve --model llm.gguf --vision vision.gguf --port 8765 [driver options]
  python3 tools/habitat/habitat_client.py --config r2r_val_unseen.yaml \\
      --server http://127.0.0.1:8765 --out results/val_unseen.jsonl
"""

import argparse
import base64
import json
import math
import os
import re
import struct
import sys
import time
import urllib.error
import urllib.request
import zlib

import numpy as np

ACTION_CODES = (0, 1, 2, 3)  # VLN-CE's: STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT
# Habitat's measures behind results.jsonl's required fields, and the optional ones.
REQUIRED_METRICS = {"success": "success", "spl": "spl", "os": "oracle_success", "ne": "distance_to_goal"}
OPTIONAL_METRICS = {"tl": "path_length", "ndtw": "ndtw"}


class ServerError(RuntimeError):
    """A request the server refused or could not answer, with the server's own message."""


def png_rgb(rgb):
    """An H x W x 3 uint8 array as an 8-bit RGB PNG (lossless, so the server sees these pixels)."""
    rgb = np.ascontiguousarray(rgb[:, :, :3], dtype=np.uint8)
    height, width = rgb.shape[:2]
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)  # filter byte 0 on every row
    rows[:, 1:] = rgb.reshape(height, 3 * width)

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) +
            chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)) + chunk(b"IEND", b""))


def depth_f32(depth_m):
    """Depth in metres (H x W or H x W x 1; 0 or NaN = no reading) as the API's f32_m object."""
    depth = np.asarray(depth_m, dtype="<f4")
    depth = depth.reshape(depth.shape[0], depth.shape[1])
    return {"format": "f32_m", "width": int(depth.shape[1]), "height": int(depth.shape[0]),
            "data": base64.b64encode(np.ascontiguousarray(depth).tobytes()).decode("ascii")}


def habitat_pose(position, rotation):
    """A Habitat sensor pose (y up, looking along -z: the API's convention) as the API's object.

    `rotation` is Habitat's numpy-quaternion (fields w, x, y, z); the API wants [x, y, z, w].
    """
    return {"position": [float(v) for v in position],
            "quaternion": [float(rotation.x), float(rotation.y), float(rotation.z), float(rotation.w)]}


def pinhole_intrinsics(width, height, hfov_deg):
    """Habitat's pinhole camera: square pixels, principal point at the image centre."""
    fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return {"fx": fx, "fy": fx, "cx": width / 2.0, "cy": height / 2.0}


class EdgeVlnClient:
    """The /v1 JSON API of `edgevln serve`: sessions and steps."""

    def __init__(self, server, token=None, timeout=120.0):
        self.server = server.rstrip("/")
        self.token = token
        self.timeout = timeout

    def _request(self, method, path, body=None):
        url = self.server + path
        data = None if body is None else json.dumps(body).encode("utf-8")
        request = urllib.request.Request(url, data=data, method=method)
        if data is not None:
            request.add_header("Content-Type", "application/json")
        if self.token:
            request.add_header("Authorization", "Bearer " + self.token)
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as reply:
                return json.loads(reply.read().decode("utf-8"))
        except urllib.error.HTTPError as e:
            text = e.read().decode("utf-8", "replace")
            try:
                message = json.loads(text)["error"]
            except (ValueError, KeyError, TypeError):
                message = text.strip() or e.reason
            raise ServerError(f"{method} {url}: HTTP {e.code}: {message}") from None
        except (urllib.error.URLError, OSError) as e:
            raise ServerError(f"{method} {url}: no answer ({getattr(e, 'reason', e)})") from None

    def open_session(self, instruction):
        return self._request("POST", "/v1/sessions", {"instruction": instruction})["session"]

    def step(self, session, rgb, depth_m=None, pose=None, intrinsics=None):
        """One observation in; the server's step reply (its "action" is a VLN-CE code) out."""
        body = {"rgb": base64.b64encode(png_rgb(rgb)).decode("ascii")}
        if depth_m is not None:
            body["depth"] = depth_f32(depth_m)
        if pose is not None:
            body["pose"] = pose
        if intrinsics is not None:
            body["intrinsics"] = intrinsics
        reply = self._request("POST", f"/v1/sessions/{session}/step", body)
        if reply.get("action") not in ACTION_CODES:
            raise ServerError(f"step reply: expected an action 0-3, got {reply.get('action')!r}")
        return reply

    def close_session(self, session):
        self._request("DELETE", f"/v1/sessions/{session}")


def completed_ids(path):
    """Episode ids already in a results file; drops a truncated last line left by a killed run."""
    done = set()
    if not os.path.exists(path):
        return done
    with open(path, "rb") as f:
        data = f.read()
    cut = data.rfind(b"\n") + 1
    if cut < len(data):
        with open(path, "r+b") as f:
            f.truncate(cut)
    for number, line in enumerate(data[:cut].splitlines(), 1):
        if line.strip():
            try:
                done.add(int(json.loads(line)["episode_id"]))
            except (ValueError, KeyError, TypeError):
                sys.exit(f"{path}:{number}: not a results line with an integer episode_id")
    return done


def append_line(path, record):
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")
        f.flush()
        os.fsync(f.fileno())


def parse_shard(shard, environ=os.environ):
    """--shard "i/N", "auto" or "auto/N" -> (i, N), as `edgevln eval` reads it: auto takes the
    index from SLURM_ARRAY_TASK_ID (else SLURM_PROCID) and, unless N is given, the count from
    SLURM_ARRAY_TASK_COUNT (else SLURM_NTASKS)."""
    head, slash, tail = shard.partition("/")
    whole = re.compile(r"[0-9]{1,9}")
    if head == "auto":
        if slash and not (whole.fullmatch(tail) and int(tail) >= 1):
            sys.exit(f"--shard: expected auto/N with N >= 1, got {shard!r}")
        for index_var, count_var in (("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT"),
                                     ("SLURM_PROCID", "SLURM_NTASKS")):
            if index_var in environ:
                index, count = environ[index_var], tail or environ.get(count_var, "")
                break
        else:
            sys.exit(f"--shard {shard}: no Slurm task in the environment (neither "
                     "SLURM_ARRAY_TASK_ID nor SLURM_PROCID is set); outside Slurm give --shard i/N")
        if not count:
            sys.exit(f"--shard {shard}: {index_var} is set but the task count is not; "
                     "give --shard auto/N")
    else:
        index, count = head, tail
    if not (whole.fullmatch(index) and whole.fullmatch(count) and int(index) < int(count)):
        sys.exit(f"--shard: expected i/N with 0 <= i < N, auto or auto/N, got {shard!r}"
                 + (f" (index {index}, count {count})" if head == "auto" else ""))
    return int(index), int(count)


def shard_of(episodes, shard, limit, by="episode"):
    """The shard's episodes in their order, at most `limit` of them (0 = all). By episode:
    positions k with k mod N == i. By scene, as `edgevln eval --shard-by scene`: every scene's
    episodes in one shard, scenes by episode count (most first, ties by first appearance), each
    to the shard with the fewest episodes so far (ties: the lowest index)."""
    index, count = parse_shard(shard)
    if by == "episode":
        mine = [e for k, e in enumerate(episodes) if k % count == index]
    elif by == "scene":
        first, sizes = {}, {}
        for k, e in enumerate(episodes):
            first.setdefault(e.scene_id, k)
            sizes[e.scene_id] = sizes.get(e.scene_id, 0) + 1
        load, owner = [0] * count, {}
        for scene in sorted(sizes, key=lambda s: (-sizes[s], first[s])):
            lightest = load.index(min(load))
            owner[scene] = lightest
            load[lightest] += sizes[scene]
        mine = [e for e in episodes if owner[e.scene_id] == index]
    else:
        sys.exit(f"--shard-by: expected episode | scene, got {by!r}")
    return mine[:limit] if limit > 0 else mine


def camera_pose(env, sensor):
    """The RGB sensor's pose (not the agent body's, which stands on the floor)."""
    states = env.sim.get_agent_state().sensor_states
    if sensor not in states:
        raise RuntimeError(f"the agent has no sensor '{sensor}' (it has {sorted(states)}): "
                           "pass the RGB sensor's uuid with --sensor")
    return habitat_pose(states[sensor].position, states[sensor].rotation)


def run_episode(env, client, max_steps, hfov_deg, depth_to_metres, sensor="rgb"):
    """One episode: Habitat steps, the server decides. Returns the actions taken."""
    obs = env.reset()
    episode = env.current_episode
    session = client.open_session(episode.instruction.instruction_text)
    actions = []
    try:
        for _ in range(max_steps):
            depth = depth_to_metres(obs["depth"]) if "depth" in obs else None
            height, width = (obs["rgb"] if depth is None else depth).shape[:2]  # the depth's pixels
            reply = client.step(session, obs["rgb"], depth_m=depth, pose=camera_pose(env, sensor),
                                intrinsics=pinhole_intrinsics(width, height, hfov_deg))
            actions.append(reply["action"])
            obs = env.step(reply["action"])  # the integer code: habitat's action keys vary by version
            if reply["action"] == 0 or env.episode_over:
                break
    except BaseException:
        try:  # the episode's error is the one to report, not a failed clean-up
            client.close_session(session)
        except ServerError:
            pass
        raise
    client.close_session(session)
    return episode, actions


def metric(metrics, name):
    value = float(metrics[name])
    if not math.isfinite(value):
        raise RuntimeError(f"Habitat's measure '{name}' is {value}")
    return value


def result_record(episode, actions, metrics, wall_s):
    """The fields of `edgevln eval`'s results.jsonl from Habitat's metrics; a measure the task
    config lacks is a required field's error, or an optional field left out."""
    missing = [m for m in REQUIRED_METRICS.values() if m not in metrics]
    if missing:
        raise RuntimeError(f"the task config measures no {', '.join(missing)} (it has "
                           f"{sorted(metrics)}): add them to its measurements")
    info = getattr(episode, "info", None) or {}
    record = {"scene_id": episode.scene_id, "episode_id": int(episode.episode_id)}
    record.update({field: metric(metrics, name) for field, name in REQUIRED_METRICS.items()})
    record.update({field: metric(metrics, name) for field, name in OPTIONAL_METRICS.items()
                   if name in metrics})
    record.update({
        "steps": len(actions), "episode_instruction": episode.instruction.instruction_text,
        "trajectory_id": int(getattr(episode, "trajectory_id", 0) or 0),
        "geodesic_distance": float(info.get("geodesic_distance", 0.0)),
        "stop_called": bool(actions and actions[-1] == 0), "agent": "driver-habitat",
        "wall_s": wall_s, "actions": "".join(str(a) for a in actions),
    })
    return record


def evaluate(env, client, out_path, shard="0/1", limit=0, max_steps=500, hfov_deg=79.0,
             depth_to_metres=lambda d: d, sensor="rgb", shard_by="episode"):
    """Every episode of the shard not yet in `out_path`, one results line each."""
    mine = shard_of(list(env.episodes), shard, limit, shard_by)
    done = completed_ids(out_path)
    todo = [e for e in mine if int(e.episode_id) not in done]
    env.episode_iterator = iter(todo)
    successes = 0
    for n in range(len(todo)):
        start = time.time()
        episode, actions = run_episode(env, client, max_steps, hfov_deg, depth_to_metres, sensor)
        record = result_record(episode, actions, env.get_metrics(), time.time() - start)
        if n == 0:
            absent = [name for field, name in OPTIONAL_METRICS.items() if field not in record]
            if absent:
                print(f"warning: the task config measures no {', '.join(absent)}: those results "
                      "fields are left out (edgevln merge then counts them as 0)", file=sys.stderr)
        append_line(out_path, record)
        successes += record["success"] > 0.5
        print(f"\r{len(mine) - len(todo) + n + 1}/{len(mine)}  SR {100.0 * successes / (n + 1):5.1f}% "
              "(this run)", end="", file=sys.stderr, flush=True)
    if todo:
        print(file=sys.stderr)


def make_env(config_path):
    import habitat  # here, so that --help and the tests work without habitat

    try:  # VLN-CE's (or StreamVLN's) extensions register the VLN task, measures and sensors
        import habitat_extensions  # noqa: F401
    except ImportError:
        print("warning: habitat_extensions not importable; the VLN task may be missing", file=sys.stderr)
    return habitat.Env(config=habitat.get_config(config_path))


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True, help="VLN task config (yaml) with RGB and DEPTH sensors")
    p.add_argument("--server", default="http://127.0.0.1:8765", help="edgevln serve's URL")
    p.add_argument("--token", default=os.environ.get("EDGEVLN_TOKEN"),
                   help="the server's --token (default: $EDGEVLN_TOKEN)")
    p.add_argument("--out", required=True, help="results JSONL (appended; resumes)")
    p.add_argument("--shard", default="0/1",
                   help="i/N: this run is shard i of N; auto: i and N from Slurm's environment; "
                        "auto/N: only i from there")
    p.add_argument("--shard-by", default="episode", choices=("episode", "scene"),
                   help="episode: positions k with k mod N == i; scene: whole scenes per shard")
    p.add_argument("--limit", type=int, default=0, help="at most this many episodes of the shard")
    p.add_argument("--max-steps", type=int, default=500)
    p.add_argument("--sensor", default="rgb", help="the RGB sensor's uuid (its pose is the camera's)")
    p.add_argument("--hfov", type=float, default=79.0, help="the sensors' HFOV, degrees (StreamVLN: 79)")
    p.add_argument("--min-depth", type=float, default=0.0, help="the depth sensor's MIN_DEPTH, m")
    p.add_argument("--max-depth", type=float, default=10.0, help="the depth sensor's MAX_DEPTH, m")
    p.add_argument("--no-depth-normalized", dest="depth_normalized", action="store_false",
                   help="depth observations are metres (NORMALIZE_DEPTH: False); default: in [0, 1]")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per HTTP request")
    return p.parse_args(argv)


def main():
    args = parse_args()
    if args.depth_normalized:
        span = args.max_depth - args.min_depth
        to_metres = lambda d: args.min_depth + np.asarray(d, dtype=np.float32) * span  # noqa: E731
    else:
        to_metres = lambda d: d  # noqa: E731
    try:
        evaluate(make_env(args.config), EdgeVlnClient(args.server, args.token, args.timeout),
                 args.out, args.shard, args.limit, args.max_steps, args.hfov, to_metres, args.sensor,
                 args.shard_by)
    except (ServerError, RuntimeError) as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
