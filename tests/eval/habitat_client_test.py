"""The Habitat bridge (tools/habitat/habitat_client.py) against the real `edgevln serve`.

Habitat does not run here, so the recorded frame directory stands in for it: each step the
client sends a frame (RGB as PNG, depth as float32 metres, the pose, the intrinsics) and the
server's replies must be, step for step, what `edgevln run` gives on the same directory. The
pruning voxel is raised so that pruning drops tokens: a wrong depth, pose or intrinsics
encoding then changes the kept tokens, the decision margins and so the replies. The episode
loop (`evaluate`) runs over a Habitat-shaped replay of the same frames: its records, resume and
shards. Errors must carry the server's message."""
import argparse
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
from PIL import Image

# The shipped file's edgevln.driver keys set its answer decoding for both.
DRIVER_FLAGS = ["--threads", "1", "--voxel", "1.0"]
TOKEN = "habitat-client-test"
# The step fields that depend on the observation and the model; "ms" is timing.
COMPARED = ("step", "action", "generated", "window_start", "chunk", "text", "prefill_tokens",
            "decode_steps", "drafted_tokens", "accepted_tokens", "prune", "decision_margin")


def check(condition, message):
    if not condition:
        sys.exit("FAIL: " + message)


def check_shards_as_eval(hc, args):
    """The client's shards are `edgevln eval`'s: by scene over 40 generated episodes (11
    scenes), each shard's episodes as the forward agent's run of that shard records them; and
    --shard auto reads Slurm's variables as eval does."""
    import gzip
    episodes_path = os.path.join(args.work, "shards.json.gz")
    subprocess.run([args.edgevln, "episodes", "--split", "val_unseen", "--count", "40",
                    "--out", episodes_path], check=True, capture_output=True)
    episodes = [type("Episode", (), e) for e in json.load(gzip.open(episodes_path))["episodes"]]
    out = os.path.join(args.work, "shards")
    for by in ("scene", "episode"):
        shutil.rmtree(out, ignore_errors=True)
        for i in range(4):
            subprocess.run([args.edgevln, "eval", "--episodes", episodes_path, "--agent", "forward",
                            "--shard", f"{i}/4", "--shard-by", by, "--out", out],
                           check=True, capture_output=True)
            ran = [json.loads(line)["episode_id"]
                   for line in open(os.path.join(out, f"results-shard-{i}-of-4.jsonl"))]
            mine = [int(e.episode_id) for e in hc.shard_of(episodes, f"{i}/4", 0, by)]
            check(ran == mine, f"shard {i}/4 by {by}: eval ran {ran}, the client takes {mine}")
            if by == "scene":
                scenes = {e.scene_id for e in episodes if int(e.episode_id) in ran}
                others = {e.scene_id for e in episodes if int(e.episode_id) not in ran}
                check(not scenes & others, f"shard {i}/4 by scene shares scenes {scenes & others}")
    check(hc.parse_shard("auto", {"SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_COUNT": "4"})
          == (2, 4), "auto from an array task")
    check(hc.parse_shard("auto/8", {"SLURM_ARRAY_TASK_ID": "5", "SLURM_ARRAY_TASK_COUNT": "1"})
          == (5, 8), "auto/N keeps N")
    check(hc.parse_shard("auto", {"SLURM_PROCID": "1", "SLURM_NTASKS": "3"}) == (1, 3),
          "auto from an srun task")
    for bad in ("auto", "4/4", "a/2", "auto/", "\u00b2/4"):
        try:
            hc.parse_shard(bad, {})
            check(False, f"--shard {bad} was accepted")
        except SystemExit as e:
            check("--shard" in str(e), f"--shard {bad}: {e}")


def load_client(path):
    spec = importlib.util.spec_from_file_location("habitat_client", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def read_frames(frames_dir):
    meta = json.load(open(os.path.join(frames_dir, "meta.json")))
    poses = [json.loads(line) for line in open(os.path.join(frames_dir, "poses.jsonl"))]
    frames = []
    for pose in poses:
        name = "%06d.png" % pose["frame"]
        rgb = np.array(Image.open(os.path.join(frames_dir, "frames", name)).convert("RGB"))
        mm = np.array(Image.open(os.path.join(frames_dir, "depth", name)))
        # As the server's png16_mm decoding: millimetres / 1000 in float32 (0 = no reading).
        depth = mm.astype(np.float32) / np.float32(1000.0)
        frames.append({"rgb": rgb, "depth": depth, "camera_to_world": pose["camera_to_world"],
                       "intrinsics": pose["intrinsics"]})
    return meta, frames


class Quaternion:
    """numpy-quaternion's fields, as Habitat's agent state holds its rotation."""

    def __init__(self, w, x, y, z):
        self.w, self.x, self.y, self.z = w, x, y, z


def rotation_of(m):
    """The rotation in a row-major camera_to_world whose trace is > -1 (the frames only yaw)."""
    w = math.sqrt(max(0.0, 1.0 + m[0] + m[5] + m[10])) / 2.0
    return Quaternion(w, (m[9] - m[6]) / (4 * w), (m[2] - m[8]) / (4 * w), (m[4] - m[1]) / (4 * w))


class ReplayEnv:
    """The part of habitat.Env the client uses, replaying one frame directory per episode."""

    class Episode:
        def __init__(self, episode_id, meta):
            self.episode_id = episode_id
            self.scene_id = meta["scene_id"]
            self.trajectory_id = meta["trajectory_id"]
            self.info = {"geodesic_distance": 7.5}
            self.instruction = type("Instruction", (), {"instruction_text": meta["instruction"]})

    class Sim:
        def __init__(self, env):
            self.env = env

        def get_agent_state(self):
            m = self.env.frames[self.env.index]["camera_to_world"]
            pose = type("Pose", (), {})
            camera, body = pose(), pose()
            camera.position, camera.rotation = [m[3], m[7], m[11]], rotation_of(m)
            body.position, body.rotation = [m[3], 0.0, m[11]], Quaternion(1.0, 0.0, 0.0, 0.0)
            body.sensor_states = {"rgb": camera, "depth": camera}  # the body stands on the floor
            return body

    def __init__(self, meta, frames, episode_ids, length):
        self.meta, self.frames, self.length = meta, frames[:length], length
        self.episodes = [ReplayEnv.Episode(i, meta) for i in episode_ids]
        self.episode_iterator = iter(self.episodes)
        self.sim = ReplayEnv.Sim(self)
        self.current_episode = None
        self.index = 0
        self.episode_over = False
        self.metrics = {"success": 0.0, "spl": 0.0, "oracle_success": 1.0, "path_length": 3.25,
                        "ndtw": 0.5}

    def observation(self):
        f = self.frames[self.index]
        return {"rgb": f["rgb"], "depth": f["depth"][:, :, None]}  # Habitat's H x W x 1

    def reset(self):
        self.current_episode = next(self.episode_iterator)
        self.index = 0
        self.episode_over = False
        return self.observation()

    def step(self, action):
        check(action in (0, 1, 2, 3), f"env.step got {action!r}, expected a VLN-CE action code")
        self.index += 1
        self.episode_over = self.index + 1 >= self.length
        return self.observation()

    def get_metrics(self):
        return dict(self.metrics, distance_to_goal=self.meta["ne"])


def start_server(args):
    server = subprocess.Popen(
        [args.edgevln, "serve", "--model", os.path.join(args.model_dir, "llm.gguf"),
         "--vision", os.path.join(args.model_dir, "vision.gguf"), "--port", "0",
         "--token", TOKEN] + DRIVER_FLAGS,
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in server.stdout:
        if "listening on " in line:
            return server, line.split("listening on ")[1].strip()
    sys.exit("FAIL: edgevln serve exited before listening")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--edgevln", required=True)
    ap.add_argument("--client", required=True)
    ap.add_argument("--frames", required=True)
    ap.add_argument("--model-dir", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    hc = load_client(args.client)
    meta, frames = read_frames(args.frames)

    native = os.path.join(args.work, "run.jsonl")
    subprocess.run([args.edgevln, "run", "--model", os.path.join(args.model_dir, "llm.gguf"),
                    "--vision", os.path.join(args.model_dir, "vision.gguf"), "--frames", args.frames,
                    "--out", native] + DRIVER_FLAGS, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    expected = [json.loads(line) for line in open(native)]
    check(len(expected) == len(frames), f"edgevln run wrote {len(expected)} steps for {len(frames)} frames")
    check(any(s.get("prune") and s["prune"]["tokens_kept"] < s["prune"]["tokens_in"] for s in expected),
          "pruning dropped no token, so the test cannot see the depth and pose encoding")

    server, url = start_server(args)
    try:
        client = hc.EdgeVlnClient(url, token=TOKEN, timeout=60)

        def check_replies(replies, what):
            for k, reply in enumerate(replies):
                for key in (key for key in COMPARED if key in expected[k]):  # run omits what is unset
                    check(reply.get(key) == expected[k][key],
                          f"{what}, step {k}: '{key}' is {reply.get(key)!r} from the server, "
                          f"{expected[k][key]!r} from edgevln run")

        # The protocol: every frame, every reply field as the native replay.
        session = client.open_session(meta["instruction"])
        direct = [client.step(session, f["rgb"], depth_m=f["depth"],
                              pose={"camera_to_world": f["camera_to_world"]},
                              intrinsics=f["intrinsics"]) for f in frames]
        check_replies(direct, "direct steps")
        client.close_session(session)
        # The server decodes as the model file's edgevln.driver keys say (4-action answers).
        check(all(len(r["chunk"]) == 4 for r in direct if r["generated"]),
              "the server's chunks are not all 4 actions long")

        # The episode loop: Habitat-shaped episodes (pose as position + quaternion), resume, shards.
        length = 40
        out = os.path.join(args.work, "results.jsonl")
        env = ReplayEnv(meta, frames, [82, 83, 84], length)
        replies = []

        class RecordingClient(hc.EdgeVlnClient):
            def step(self, *a, **k):
                replies.append(super().step(*a, **k))
                return replies[-1]

        hc.evaluate(env, RecordingClient(url, token=TOKEN, timeout=60), out, limit=2,
                    hfov_deg=meta["hfov_deg"])
        check(len(replies) == 2 * (length - 1), f"{len(replies)} steps for 2 episodes of {length} frames")
        check_replies(replies[:length - 1], "episode loop")  # pose as quaternion, intrinsics from HFOV
        records = [json.loads(line) for line in open(out)]
        check([r["episode_id"] for r in records] == [82, 83], f"first run wrote {records}")
        want = "".join(str(s["action"]) for s in expected[:length - 1])
        for r in records:
            check(r["actions"] == want, f"episode {r['episode_id']}: actions {r['actions']}, expected {want}")
            check(r["steps"] == length - 1 and r["ne"] == meta["ne"] and r["os"] == 1.0 and
                  r["episode_instruction"] == meta["instruction"] and r["agent"] == "driver-habitat",
                  f"record fields: {r}")
        with open(out, "a") as f:
            f.write('{"episode_id": 99, "succ')  # a run killed mid-line
        hc.evaluate(ReplayEnv(meta, frames, [82, 83, 84], length), client, out, hfov_deg=meta["hfov_deg"])
        ids = [json.loads(line)["episode_id"] for line in open(out)]
        check(ids == [82, 83, 84], f"resumed run: episode ids {ids}, expected [82, 83, 84]")
        check(all(r["tl"] == 3.25 and r["ndtw"] == 0.5 for r in map(json.loads, open(out))),
              "the optional measures did not reach the records")
        partial = ReplayEnv(meta, frames, [90, 91], 4)
        partial.metrics = {"success": 0.0, "spl": 0.0, "oracle_success": 0.0}  # no tl, no ndtw
        hc.evaluate(partial, client, os.path.join(args.work, "partial.jsonl"), hfov_deg=meta["hfov_deg"])
        records = [json.loads(line) for line in open(os.path.join(args.work, "partial.jsonl"))]
        check(len(records) == 2 and all("tl" not in r and "ndtw" not in r for r in records),
              f"records without the optional measures: {records}")
        unmeasured = ReplayEnv(meta, frames, [92], 4)
        unmeasured.metrics = {"success": 0.0}
        try:
            hc.evaluate(unmeasured, client, os.path.join(args.work, "unmeasured.jsonl"))
            check(False, "a config without spl and oracle_success was accepted")
        except RuntimeError as e:
            check("measures no spl, oracle_success" in str(e), f"error message: {e}")
        shard = os.path.join(args.work, "shard.jsonl")
        hc.evaluate(ReplayEnv(meta, frames, [82, 83, 84], 8), client, shard, shard="1/2",
                    hfov_deg=meta["hfov_deg"])
        ids = [json.loads(line)["episode_id"] for line in open(shard)]
        check(ids == [83], f"shard 1/2 of [82, 83, 84]: {ids}")
        check_shards_as_eval(hc, args)

        # Errors name the request and carry the server's message.
        for call, status, words in (
                (lambda: client.step("no-such-session", frames[0]["rgb"]), 404, "session"),
                (lambda: client.open_session(""), 400, "instruction"),
                (lambda: hc.EdgeVlnClient(url, token="wrong").open_session("go"), 401, "Bearer")):
            try:
                call()
                check(False, f"expected HTTP {status}")
            except hc.ServerError as e:
                check(f"HTTP {status}" in str(e) and words in str(e), f"error message: {e}")
    finally:
        server.terminate()
        server.wait(timeout=30)
    check(server.returncode == 0, f"edgevln serve exited with {server.returncode} after SIGTERM")
    print("habitat client: protocol, episode loop, resume, shards and errors as expected")


if __name__ == "__main__":
    main()
