#!/usr/bin/env python3
"""Writes the regression corpus: malformed episode, ground-truth, frame-directory, image, GGUF
and HTTP inputs and bad flags, each beside the outcome it must get (cases.tsv).

Run from a built tree: the valid bases come from the project's own commands and files, so the
corpus is reproducible from a checkout (`make_corpus.py --edgevln build/bin/edgevln`). The
output is checked in; run_corpus.py replays it.
"""
import argparse
import copy
import gzip
import json
import os
import shutil
import struct
import subprocess
import sys
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")
cases = []  # (name, command, expect, gist)


def case(name, command, expect, gist):
    assert "\t" not in gist and all(c[0] != name for c in cases), name
    cases.append((name, command, expect, gist))


def write(rel, data):
    path = os.path.join(CORPUS, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if os.path.islink(path):  # a frame case's link to the base: replace the link, not the base
        os.remove(path)
    with open(path, "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())
    return path


def dumps(value):
    return json.dumps(value, separators=(",", ":"), sort_keys=True)


# ---- PNG pieces, written here so a corrupt chunk is exactly what the case says ----
def png_chunk(kind, body, crc=None):
    crc = zlib.crc32(kind + body) if crc is None else crc
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc & 0xFFFFFFFF)


def png(width, height, colour_type=2, depth=8, rows=None, ihdr_crc=None, end=True):
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour_type]
    if rows is None:
        row = bytes([0]) + bytes((i * 7) % 256 for i in range(width * channels * depth // 8))
        rows = row * height
    data = b"\x89PNG\r\n\x1a\n"
    data += png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0),
                      ihdr_crc)
    data += png_chunk(b"IDAT", zlib.compress(rows))
    if end:
        data += png_chunk(b"IEND", b"")
    return data


def episodes_cases(base, base_gt):
    cmd = "eval --agent forward --episodes {input} --gt {base}/episodes_gt.json --out {out}"
    e0 = base["episodes"][0]

    def mutated(edit):
        doc = copy.deepcopy(base)
        edit(doc)
        return dumps(doc)

    def ep_edit(fn):
        return lambda d: fn(d["episodes"][0])

    raw = {
        "not-json": ("this is not json", "parse error"),
        "empty-file": ("", "parse error"),
        "truncated": (dumps(base)[: len(dumps(base)) // 2], "parse error"),
        "top-level-array": ("[]", ""),
        "top-level-string": ('"episodes"', ""),
        "nan-literal": (dumps(base).replace('"radius":', '"radius":NaN,"x":', 1), "parse error"),
        "deep-nesting": ("[" * 100000 + "]" * 100000, ""),
        "utf8-bom": ("\ufeff" + dumps(base), ""),
        "invalid-utf8-instruction": (None, ""),
    }
    for name, (text, gist) in raw.items():
        if text is None:
            data = dumps(base).encode().replace(
                e0["instruction"]["instruction_text"][:5].encode(), b"\xff\xfe", 1)
            write(f"episodes/{name}.json", data)
        else:
            write(f"episodes/{name}.json", text)
        case(f"episodes/{name}.json", cmd, "exit 0" if name == "utf8-bom" else "exit 1", gist)

    edits = {
        "no-episodes-key": (lambda d: d.pop("episodes"), 'missing field "episodes"'),
        "episodes-object": (lambda d: d.update(episodes={"a": 1}), ""),
        "episodes-empty": (lambda d: d.update(episodes=[]), ""),
        "episode-number": (lambda d: d["episodes"].__setitem__(0, 7), ""),
        "missing-episode-id": (ep_edit(lambda e: e.pop("episode_id")), 'missing field "episode_id"'),
        "episode-id-float": (ep_edit(lambda e: e.update(episode_id=1.5)), "episode_id"),
        "episode-id-object": (ep_edit(lambda e: e.update(episode_id={})), "episode_id"),
        "episode-id-huge": (ep_edit(lambda e: e.update(episode_id=1e30)), "episode_id"),
        "duplicate-episode-id": (
            lambda d: d["episodes"][1].update(episode_id=d["episodes"][0]["episode_id"]),
            "expected each id once"),
        "missing-scene-id": (ep_edit(lambda e: e.pop("scene_id")), 'missing field "scene_id"'),
        "scene-id-number": (ep_edit(lambda e: e.update(scene_id=5)), "scene_id"),
        "scene-id-unknown": (ep_edit(lambda e: e.update(scene_id="mp3d/abc/abc.glb")), "scene"),
        "scene-id-empty": (ep_edit(lambda e: e.update(scene_id="")), "scene"),
        "trajectory-id-string": (ep_edit(lambda e: e.update(trajectory_id="x")), "trajectory_id"),
        "start-position-short": (ep_edit(lambda e: e.update(start_position=[1, 2])),
                                 "start_position"),
        "start-position-string": (ep_edit(lambda e: e.update(start_position=[1, "a", 2])),
                                  "start_position"),
        "start-position-null": (ep_edit(lambda e: e.update(start_position=None)), "start_position"),
        "start-position-outside": (ep_edit(lambda e: e.update(start_position=[500.0, 0.0, 500.0])),
                                   ""),
        "start-rotation-short": (ep_edit(lambda e: e.update(start_rotation=[0, 0, 1])),
                                 "start_rotation"),
        "start-rotation-zero": (ep_edit(lambda e: e.update(start_rotation=[0, 0, 0, 0])), ""),
        "goals-empty": (ep_edit(lambda e: e.update(goals=[])), "goals"),
        "goals-object": (ep_edit(lambda e: e.update(goals={"position": [0, 0, 0]})), "goals"),
        "goal-no-position": (ep_edit(lambda e: e["goals"][0].pop("position")), "position"),
        "goal-position-long": (ep_edit(lambda e: e["goals"][0].update(position=[1, 2, 3, 4])),
                               "position"),
        "goal-outside": (ep_edit(lambda e: e["goals"][0].update(position=[-400.0, 0.0, 3.0])), ""),
        "radius-negative": (ep_edit(lambda e: e["goals"][0].update(radius=-1.0)), "radius"),
        "radius-string": (ep_edit(lambda e: e["goals"][0].update(radius="3")), "radius"),
        "radius-null": (ep_edit(lambda e: e["goals"][0].update(radius=None)), ""),
        "geodesic-negative": (ep_edit(lambda e: e["info"].update(geodesic_distance=-2.0)),
                              "geodesic_distance"),
        "geodesic-string": (ep_edit(lambda e: e["info"].update(geodesic_distance="far")),
                            "geodesic_distance"),
        "geodesic-overflow": (None, ""),
        "info-missing": (ep_edit(lambda e: e.pop("info")), ""),
        "instruction-missing": (ep_edit(lambda e: e.pop("instruction")),
                                'missing field "instruction"'),
        "instruction-text-missing": (ep_edit(lambda e: e["instruction"].pop("instruction_text")),
                                     "instruction_text"),
        "instruction-text-number": (ep_edit(lambda e: e["instruction"].update(instruction_text=3)),
                                    "instruction_text"),
        "instruction-text-empty": (ep_edit(lambda e: e["instruction"].update(instruction_text="")),
                                   ""),
        "instruction-tokens-strings": (
            ep_edit(lambda e: e["instruction"].update(instruction_tokens=["a", "b"])), ""),
        "reference-path-empty": (ep_edit(lambda e: e.update(reference_path=[])), "reference_path"),
        "reference-path-point-short": (ep_edit(lambda e: e.update(reference_path=[[1, 2]])),
                                       "reference_path"),
        "reference-path-string": (ep_edit(lambda e: e.update(reference_path="here")),
                                  "reference_path"),
        "vocab-not-list": (lambda d: d.update(instruction_vocab={"word_list": 5}), ""),
    }
    accepted = {"episodes-empty", "radius-null", "vocab-not-list"}  # meaningful: none, default, unused
    for name, (edit, gist) in edits.items():
        if edit is None:  # a number JSON cannot hold as a double
            text = dumps(base).replace('"geodesic_distance":', '"geodesic_distance":1e999,"y":', 1)
        else:
            text = mutated(edit)
        write(f"episodes/{name}.json", text)
        case(f"episodes/{name}.json", cmd, "exit 0" if name in accepted else "exit 1", gist)

    good = dumps(base).encode()
    gz = gzip.compress(good, mtime=0)
    write("episodes/plain-json-named-gz.json.gz", good)
    case("episodes/plain-json-named-gz.json.gz", cmd, "exit 0", "")
    flipped = bytearray(gz)
    flipped[len(flipped) // 2] ^= 0xFF
    write("episodes/gzip-corrupt.json.gz", bytes(flipped))
    case("episodes/gzip-corrupt.json.gz", cmd, "exit 1", "")
    write("episodes/gzip-truncated.json.gz", gz[: len(gz) // 2])
    case("episodes/gzip-truncated.json.gz", cmd, "exit 1", "")
    write("episodes/gzip-of-garbage.json.gz", gzip.compress(b"\x00\x01garbage", mtime=0))
    case("episodes/gzip-of-garbage.json.gz", cmd, "exit 1", "parse error")
    write("episodes/gzip-bad-crc.json.gz", gz[:-8] + struct.pack("<I", zlib.crc32(good) ^ 1)
          + gz[-4:])
    case("episodes/gzip-bad-crc.json.gz", cmd, "exit 1", "")

    gt_cmd = "eval --agent forward --episodes {base}/episodes.json --gt {input} --out {out}"
    key0 = sorted(base_gt)[0]
    gt_edits = {
        "not-json": "not json",
        "top-level-array": "[]",
        "entry-number": dumps({**base_gt, key0: 3}),
        "no-locations": dumps({**base_gt, key0: {k: v for k, v in base_gt[key0].items()
                                                 if k != "locations"}}),
        "locations-empty": dumps({**base_gt, key0: {**base_gt[key0], "locations": []}}),
        "location-short": dumps({**base_gt, key0: {**base_gt[key0], "locations": [[1, 2]]}}),
        "location-string": dumps({**base_gt, key0: {**base_gt[key0], "locations": [["a", 1, 2]]}}),
        "actions-strings": dumps({**base_gt, key0: {**base_gt[key0], "actions": ["x"]}}),
        "forward-steps-string": dumps({**base_gt, key0: {**base_gt[key0], "forward_steps": "n"}}),
        "missing-episode": dumps({k: v for k, v in base_gt.items() if k != key0}),
        "empty-object": "{}",
    }
    # An episode the ground truth lacks is scored against its reference_path.
    for name, text in gt_edits.items():
        write(f"ground-truth/{name}.json", text)
        case(f"ground-truth/{name}.json", gt_cmd,
             "exit 0" if name in ("missing-episode", "empty-object") else "exit 1", "")


def frames_cases(base_dir):
    cmd = "run --model {llm} --vision {vision} --frames {input} --out {out}"
    meta = json.load(open(os.path.join(base_dir, "meta.json")))
    poses = [json.loads(line) for line in open(os.path.join(base_dir, "poses.jsonl"))]
    frames = sorted(os.listdir(os.path.join(base_dir, "frames")))

    def make(name, meta_doc=None, pose_lines=None, edit_files=None, expect="exit 1", gist=""):
        # Unchanged files are links to the base directory's, so a case stores only its edit.
        root = os.path.join(CORPUS, "frames", name)
        shutil.rmtree(root, ignore_errors=True)
        for folder in ("", "frames", "depth"):
            os.makedirs(os.path.join(root, folder), exist_ok=True)
            for entry in sorted(os.listdir(os.path.join(base_dir, folder))):
                if not os.path.isdir(os.path.join(base_dir, folder, entry)):
                    target = os.path.relpath(os.path.join(base_dir, folder, entry),
                                             os.path.join(root, folder))
                    os.symlink(target, os.path.join(root, folder, entry))
        if meta_doc is not None:
            write(f"frames/{name}/meta.json",
                  meta_doc if isinstance(meta_doc, (str, bytes)) else json.dumps(meta_doc, indent=1))
        if pose_lines is not None:
            write(f"frames/{name}/poses.jsonl",
                  "".join((line if isinstance(line, str) else dumps(line)) + "\n"
                          for line in pose_lines))
        if edit_files:
            edit_files(root)
        case(f"frames/{name}", cmd, expect, gist)

    def meta_with(**changes):
        doc = copy.deepcopy(meta)
        for k, v in changes.items():
            if v is None:
                doc.pop(k, None)
            else:
                doc[k] = v
        return doc

    def intrinsics_with(**changes):
        return meta_with(intrinsics={**meta["intrinsics"], **changes})

    def poses_with(index, **changes):
        lines = copy.deepcopy(poses)
        for k, v in changes.items():
            if v is None:
                lines[index].pop(k, None)
            else:
                lines[index][k] = v
        return lines

    make("valid", expect="exit 0")
    make("meta-missing", edit_files=lambda r: os.remove(os.path.join(r, "meta.json")),
         gist="pass --instruction")
    make("meta-not-json", meta_doc="{frame_count: 3")
    make("meta-array", meta_doc="[]")
    make("meta-format-missing", meta_with(format=None), expect="exit 0")
    make("meta-format-other", meta_with(format="edgevln-frames-v9"))
    make("meta-frame-count-more", meta_with(frame_count=len(poses) + 2), gist="frame_count")
    make("meta-frame-count-negative", meta_with(frame_count=-1), gist="frame_count")
    make("meta-frame-count-huge", meta_with(frame_count=10**15), gist="frame_count")
    make("meta-frame-count-string", meta_with(frame_count="3"), gist="frame_count")
    make("meta-width-zero", meta_with(width=0))
    make("meta-height-string", meta_with(height="tall"))
    make("meta-instruction-missing", meta_with(instruction=None))
    make("meta-instruction-number", meta_with(instruction=12))
    make("meta-fx-zero", intrinsics_with(fx=0.0), gist="fx")
    make("meta-fy-negative", intrinsics_with(fy=-5.0), gist="fy")
    make("meta-cy-missing", meta_with(intrinsics={k: v for k, v in meta["intrinsics"].items()
                                                  if k != "cy"}), gist="cy")
    make("meta-intrinsics-string", meta_with(intrinsics="pinhole"))
    make("meta-depth-unit-metre", meta_with(depth_unit="metre"))
    make("meta-depth-max-negative", meta_with(depth_max_m=-1.0))
    make("meta-hfov-zero", meta_with(hfov_deg=0.0))
    # Frames without poses (or a frame without one) are replayed without pruning.
    make("poses-missing", edit_files=lambda r: os.remove(os.path.join(r, "poses.jsonl")),
         expect="exit 0")
    make("poses-empty", pose_lines=[])
    make("poses-one-fewer", pose_lines=poses[:-1])
    make("poses-line-not-json", pose_lines=[poses[0], "{oops", *poses[2:]])
    make("poses-matrix-short", pose_lines=poses_with(1, camera_to_world=[1.0] * 15),
         gist="camera_to_world")
    make("poses-matrix-string", pose_lines=poses_with(1, camera_to_world="identity"),
         gist="camera_to_world")
    make("poses-matrix-missing", pose_lines=poses_with(0, camera_to_world=None), expect="exit 0")
    make("poses-matrix-overflow",
         pose_lines=[poses[0], dumps(poses[1]).replace('"camera_to_world":[',
                                                      '"camera_to_world":[1e999,', 1)
                     .replace(",0.0,0.0,0.0,1.0]", ",0.0,0.0,1.0]", 1), *poses[2:]])
    make("poses-intrinsics-fx-zero",
         pose_lines=poses_with(2, intrinsics={**poses[2]["intrinsics"], "fx": 0.0}), gist="fx")
    make("poses-intrinsics-missing-cx",
         pose_lines=poses_with(2, intrinsics={k: v for k, v in poses[2]["intrinsics"].items()
                                              if k != "cx"}), gist="cx")
    make("poses-frame-out-of-order", pose_lines=[poses[1], poses[0], *poses[2:]])
    make("poses-action-seven", pose_lines=poses_with(0, action=7))
    make("poses-trailing-blank-line", pose_lines=[*poses, ""], expect="exit 0")

    def replace_frame(index, data, folder="frames"):
        return lambda r: write(os.path.relpath(os.path.join(r, folder, frames[index]), CORPUS),
                               data)

    first = open(os.path.join(base_dir, "frames", frames[0]), "rb").read()
    depth0 = open(os.path.join(base_dir, "depth", frames[0]), "rb").read()
    make("frame-file-missing", edit_files=lambda r: os.remove(os.path.join(r, "frames", frames[1])))
    make("frame-file-extra",
         edit_files=lambda r: os.symlink(frames[0], os.path.join(r, "frames",
                                                                 "%06d.png" % len(frames))))
    make("frame-not-png", edit_files=replace_frame(1, b"hello"))
    make("frame-empty", edit_files=replace_frame(1, b""))
    make("frame-truncated", edit_files=replace_frame(1, first[: len(first) // 2]))
    bad_crc = bytearray(first)
    bad_crc[40] ^= 0x01  # inside IDAT's compressed data
    make("frame-bad-crc", edit_files=replace_frame(1, bytes(bad_crc)), gist="CRC")
    make("frame-no-iend", edit_files=replace_frame(1, first[:-12]))
    make("frame-pixel-bomb", edit_files=replace_frame(1, png(60000, 60000, rows=b"")))
    make("frame-other-size", edit_files=replace_frame(1, png(32, 24)))
    make("frame-grey", edit_files=replace_frame(1, png(meta["width"], meta["height"], 0)),
         expect="exit 0")
    make("frame-rgba", edit_files=replace_frame(1, png(meta["width"], meta["height"], 6)),
         expect="exit 0")
    make("depth-missing", edit_files=lambda r: os.remove(os.path.join(r, "depth", frames[1])))
    make("depth-8-bit", edit_files=replace_frame(1, png(meta["width"], meta["height"], 0),
                                                 "depth"))
    make("depth-other-size", edit_files=replace_frame(1, png(16, 12, 0, 16), "depth"))
    make("depth-truncated", edit_files=replace_frame(1, depth0[: len(depth0) // 2], "depth"))
    make("depth-rgb", edit_files=replace_frame(1, first, "depth"))


def image_cases(frame_png):
    cmd = "encode --vision {vision} --image {input} --out {out}"
    jpeg = open(os.path.join(HERE, "corpus", "base", "frame.jpg"), "rb").read()
    bad_crc = bytearray(frame_png)
    bad_crc[40] ^= 0x01
    sof = jpeg.find(b"\xff\xc0")
    huge_jpeg = bytearray(jpeg)
    huge_jpeg[sof + 5:sof + 9] = struct.pack(">HH", 65000, 65000)
    items = {
        "empty.png": (b"", "exit 1", ""),
        "text.png": (b"not an image at all", "exit 1", ""),
        "png-signature-only.png": (b"\x89PNG\r\n\x1a\n", "exit 1", ""),
        "png-truncated.png": (frame_png[: len(frame_png) // 2], "exit 1", ""),
        "png-bad-crc.png": (bytes(bad_crc), "exit 1", "CRC"),
        "png-bad-ihdr-crc.png": (png(8, 8, ihdr_crc=0), "exit 1", "CRC"),
        "png-no-iend.png": (png(8, 8, end=False), "exit 1", ""),
        "png-pixel-bomb.png": (png(60000, 60000, rows=b""), "exit 1", ""),
        "png-wide-bomb.png": (png(2**31 - 1, 1, rows=b""), "exit 1", ""),
        "png-zero-width.png": (png(0, 8, rows=b""), "exit 1", ""),
        "png-bad-colour-type.png": (png(8, 8, colour_type=2, depth=3), "exit 1", ""),
        "png-short-idat.png": (png(8, 8, rows=b"\x00\x01"), "exit 1", ""),
        "png-grey.png": (png(16, 16, 0), "exit 0", ""),
        "png-rgba.png": (png(16, 16, 6), "exit 0", ""),
        "png-grey-alpha.png": (png(16, 16, 4), "exit 0", ""),
        "png-16-bit.png": (png(16, 16, 2, 16), "exit 0", ""),
        "png-1x1.png": (png(1, 1), "exit 0", ""),
        "jpeg-valid.jpg": (jpeg, "exit 0", ""),
        "jpeg-truncated.jpg": (jpeg[: len(jpeg) // 3], "exit 1", ""),
        "jpeg-soi-only.jpg": (b"\xff\xd8", "exit 1", ""),
        "jpeg-pixel-bomb.jpg": (bytes(huge_jpeg), "exit 1", ""),
        "gif.gif": (b"GIF89a\x01\x00\x01\x00\x00\x00\x00;", "exit 1", ""),
        "bmp-header-only.bmp": (b"BM" + b"\x00" * 52, "exit 1", ""),
    }
    for name, (data, expect, gist) in items.items():
        write(f"images/{name}", data)
        case(f"images/{name}", cmd, expect, gist)


def gguf_cases():
    """Edits of the shipped files, as recipes run_corpus.py applies to a copy (the files are
    megabytes; an edit is a few bytes)."""
    llm, vision, latte = ("{data}/reference-model/llm.gguf", "{data}/reference-model/vision.gguf",
                          "{data}/reference-model/latte.gguf")
    run_llm = "run --model {input} --vision {vision} --frames {frames} --out {out}"
    run_vision = "run --model {llm} --vision {input} --frames {frames} --out {out}"
    run_head = "run --model {llm} --vision {vision} --stop-head {input} --frames {frames} --out {out}"
    inspect = "inspect {input}"

    def recipe(name, base, commands, gist="", **edit):
        write(f"gguf/{name}.recipe.json", json.dumps({"base": base, **edit}, indent=1) + "\n")
        for command in commands:
            tag = command.split()[0]
            case(f"gguf/{name}.recipe.json" + ("" if tag == "run" else f"#{tag}"), command,
                 "exit 1", gist)

    qwen = "qwen2.attention.layer_norm_rms_epsilon"
    both = [run_llm, inspect]
    recipe("llm-rms-epsilon-nan", llm, both, qwen, set={qwen: "nan"})
    recipe("llm-rms-epsilon-negative", llm, both, qwen, set={qwen: -1.0})
    recipe("llm-rms-epsilon-inf", llm, both, qwen, set={qwen: "inf"})
    recipe("llm-rope-base-zero", llm, both, "qwen2.rope.freq_base", set={"qwen2.rope.freq_base": 0.0})
    recipe("llm-rope-base-nan", llm, both, "qwen2.rope.freq_base",
           set={"qwen2.rope.freq_base": "nan"})
    recipe("llm-context-length-zero", llm, [run_llm], "", set={"qwen2.context_length": 0})
    recipe("llm-block-count-zero", llm, both, "", set={"qwen2.block_count": 0})
    recipe("llm-block-count-more", llm, both, "", set={"qwen2.block_count": 9})
    recipe("llm-block-count-huge", llm, both, "", set={"qwen2.block_count": 4000000000})
    recipe("llm-embedding-length-other", llm, both, "", set={"qwen2.embedding_length": 320})
    recipe("llm-head-count-zero", llm, both, "", set={"qwen2.attention.head_count": 0})
    recipe("llm-head-count-kv-three", llm, both, "", set={"qwen2.attention.head_count_kv": 3})
    recipe("llm-head-count-kv-zero", llm, both, "", set={"qwen2.attention.head_count_kv": 0})
    recipe("llm-feed-forward-other", llm, both, "", set={"qwen2.feed_forward_length": 500})
    recipe("llm-architecture-llama", llm, both, "", set={"general.architecture": "llama"})
    recipe("llm-max-chunk-zero", llm, [run_llm], "",
           set={"edgevln.driver.max_chunk_actions": 0})
    recipe("llm-min-chunk-above-max", llm, [run_llm], "",
           set={"edgevln.driver.min_chunk_actions": 9})
    recipe("llm-weight-type-i32", llm, both, "", tensor={"blk.0.attn_q.weight": {"type": 26}})
    recipe("llm-weight-type-f64", llm, both, "", tensor={"blk.1.ffn_up.weight": {"type": 28}})
    recipe("llm-weight-type-unknown", llm, both, "", tensor={"blk.0.attn_k.weight": {"type": 77}})
    recipe("llm-norm-type-q4", llm, both, "", tensor={"blk.0.attn_norm.weight": {"type": 2}})
    recipe("llm-tensor-dim-other", llm, both, "", tensor={"blk.0.attn_q.weight": {"dim0": 128}})
    recipe("llm-tensor-offset-past-end", llm, both, "",
           tensor={"output_norm.weight": {"offset": 2**40}})
    nan32, nan16, inf16 = "0000c07f", "007e", "007c"  # little-endian
    recipe("llm-norm-weight-nan", llm, both, "output_norm.weight",
           data={"output_norm.weight": {"offset": 12, "hex": nan32}})
    recipe("llm-bias-inf", llm, both, "blk.2.attn_k.bias",
           data={"blk.2.attn_k.bias": {"offset": 0, "hex": "0000807f"}})
    recipe("llm-q4-scale-nan", llm, both, "blk.0.attn_q.weight",  # Q4_0: f16 scale, 16 bytes
           data={"blk.0.attn_q.weight": {"offset": 18 * 5, "hex": nan16}})
    recipe("llm-embedding-scale-inf", llm, ["inspect --check-weights {input}"],
           "token_embd.weight",  # Q3_K: its f16 scale ends the 110-byte block
           data={"token_embd.weight": {"offset": 108, "hex": inf16}})
    recipe("llm-truncated-half", llm, both, "", truncate=12000000)
    recipe("llm-truncated-header", llm, both, "", truncate=4096)
    recipe("llm-truncated-24-bytes", llm, both, "", truncate=24)
    recipe("llm-bad-magic", llm, both, "", bytes={"0": "47475547"})
    recipe("llm-version-99", llm, both, "", bytes={"4": "63000000"})
    recipe("llm-tensor-count-huge", llm, both, "", bytes={"8": "ffffffffffffff0f"})
    recipe("llm-kv-count-huge", llm, both, "", bytes={"16": "ffffffffffffff0f"})
    clip = "clip.vision.attention.layer_norm_epsilon"
    vboth = [run_vision, inspect]
    recipe("vision-epsilon-nan", vision, vboth, clip, set={clip: "nan"})
    recipe("vision-epsilon-negative", vision, vboth, clip, set={clip: -0.5})
    recipe("vision-image-mean-nan", vision, vboth, "image_mean", set={"clip.vision.image_mean": "nan"})
    recipe("vision-image-std-zero", vision, vboth, "image_std", set={"clip.vision.image_std": 0.0})
    recipe("vision-image-size-zero", vision, vboth, "", set={"clip.vision.image_size": 0})
    recipe("vision-patch-size-zero", vision, vboth, "", set={"clip.vision.patch_size": 0})
    recipe("vision-patch-size-odd", vision, vboth, "", set={"clip.vision.patch_size": 13})
    recipe("vision-image-size-huge", vision, vboth, "", set={"clip.vision.image_size": 4000000000})
    recipe("vision-projection-dim-other", vision, [run_vision], "",
           set={"clip.vision.projection_dim": 200})
    recipe("vision-block-count-zero", vision, vboth, "", set={"clip.vision.block_count": 0})
    recipe("vision-head-count-zero", vision, vboth, "", set={"clip.vision.attention.head_count": 0})
    recipe("vision-head-count-odd", vision, vboth, "", set={"clip.vision.attention.head_count": 7})
    recipe("vision-pooling-grid-zero", vision, vboth, "", set={"edgevln.pooling.grid": 0})
    recipe("vision-pooling-grid-huge", vision, vboth, "", set={"edgevln.pooling.grid": 4000000000})
    recipe("vision-feature-layer-past-end", vision, vboth, "",
           set={"edgevln.vision.feature_layer": 50})
    recipe("vision-weight-type-i8", vision, vboth, "", tensor={"v.patch_embd.weight": {"type": 24}})
    recipe("vision-patch-bias-nan", vision, vboth, "v.patch_embd.bias",
           data={"v.patch_embd.bias": {"offset": 0, "hex": nan32}})
    recipe("vision-truncated", vision, vboth, "", truncate=450000)
    hboth = [run_head, inspect]
    recipe("head-kind-unknown", latte, hboth, "kind", set={"edgevln.stop_head.kind": "xyzzy"})
    recipe("head-tap-layer-past-end", latte, [run_head], "tap",
           set={"edgevln.stop_head.tap_layer": 40})
    recipe("head-tap-layer-negative", latte, hboth, "tap", set={"edgevln.stop_head.tap_layer": -2})
    recipe("head-hidden-width-other", latte, hboth, "", set={"edgevln.stop_head.hidden_width": 128})
    recipe("head-latte-heads-zero", latte, hboth, "", set={"edgevln.stop_head.latte.heads": 0})
    recipe("head-latte-buffer-huge", latte, hboth, "",
           set={"edgevln.stop_head.latte.buffer": 2000000000})
    recipe("head-epsilon-nan", latte, hboth, "", set={"edgevln.stop_head.layer_norm_epsilon": "nan"})
    recipe("head-threshold-nan", latte, hboth, "",
           set={"edgevln.stop_head.trigger.threshold": "nan"})
    recipe("head-threshold-above-one", latte, hboth, "",
           set={"edgevln.stop_head.trigger.threshold": 3.0})
    recipe("head-min-steps-negative", latte, hboth, "",
           set={"edgevln.stop_head.trigger.min_steps": -4})
    # A head runs on any backbone of its widths (a quantized copy has another hash).
    write("gguf/head-backbone-hash-other.recipe.json", json.dumps(
        {"base": latte, "set": {"edgevln.stop_head.backbone.llm_sha256": "0" * 64}}, indent=1) + "\n")
    case("gguf/head-backbone-hash-other.recipe.json", run_head, "exit 0", "")
    recipe("head-truncated", latte, hboth, "", truncate=3000000)


def http_cases(png_frame):
    """Raw requests: {session} is a session the runner opened, {length} the body's length."""
    def request(name, head, body=b"", expect="http 400", gist=""):
        data = head.replace("\n", "\r\n").encode() + b"\r\n" + body
        write(f"http/{name}.http", data)
        case(f"http/{name}.http", "serve", expect, gist)

    def post(path, body, content_type="application/json", extra=""):
        return (f"POST {path} HTTP/1.1\nHost: robot\nContent-Type: {content_type}\n"
                f"Content-Length: {{length}}\n{extra}Connection: close\n", body)

    import base64
    rgb = base64.b64encode(png_frame).decode()
    step = "/v1/sessions/{session}/step"

    def step_body(**fields):
        doc = {"rgb": rgb, **fields}
        return json.dumps({k: v for k, v in doc.items() if v is not None}).encode()

    request("unknown-route", "GET /nowhere HTTP/1.1\nHost: robot\nConnection: close\n",
            expect="http 404")
    request("garbage-request-line", "\x16\x03\x01 not http at all\n")
    request("http-0.9", "GET /health\n")
    request("put-sessions", "PUT /v1/sessions HTTP/1.1\nHost: robot\nContent-Type: application/json\n"
            "Content-Length: {length}\nConnection: close\n", b'{"instruction": "go"}',
            expect="http 404")
    request("sessions-not-json", *post("/v1/sessions", b"{instruction: go"))
    request("sessions-array", *post("/v1/sessions", b"[]"))
    request("sessions-instruction-number", *post("/v1/sessions", b'{"instruction": 5}'))
    request("sessions-instruction-too-long",
            *post("/v1/sessions", json.dumps({"instruction": "a" * 5000}).encode()),
            expect="http 413", gist="--max-instruction-bytes")
    request("sessions-text-plain", *post("/v1/sessions", b'{"instruction": "go"}', "text/plain"),
            expect="http 415")
    request("sessions-no-content-type",
            "POST /v1/sessions HTTP/1.1\nHost: robot\nContent-Length: {length}\nConnection: close\n",
            b'{"instruction": "go"}', expect="http 415")
    request("sessions-gzip", *post("/v1/sessions", gzip.compress(b'{"instruction": "go"}', mtime=0),
                                   extra="Content-Encoding: gzip\n"),
            expect="http 415", gist="Content-Encoding gzip")
    request("sessions-deflate-upper", *post("/v1/sessions", b"xx", extra="Content-Encoding: DEFLATE\n"),
            expect="http 415")
    request("sessions-chunked", "POST /v1/sessions HTTP/1.1\nHost: robot\nContent-Type: "
            "application/json\nTransfer-Encoding: chunked\nConnection: close\n",
            b"5\r\n{\"a\":\r\n0\r\n\r\n", expect="http 411", gist="chunked")
    request("sessions-length-over-limit",
            "POST /v1/sessions HTTP/1.1\nHost: robot\nContent-Type: application/json\n"
            "Content-Length: 99999999999\nConnection: close\n", b"{}", expect="http 413")
    request("sessions-length-garbage",
            "POST /v1/sessions HTTP/1.1\nHost: robot\nContent-Type: application/json\n"
            "Content-Length: twelve\nConnection: close\n", b"{}")
    request("sessions-deep-json", *post("/v1/sessions", b"[" * 50000 + b"]" * 50000))
    request("sessions-invalid-utf8", *post("/v1/sessions", b'{"instruction": "\xff\xfe"}'))
    request("step-unknown-session", *post("/v1/sessions/nope/step", step_body()),
            expect="http 404")
    request("delete-unknown-session",
            "DELETE /v1/sessions/nope HTTP/1.1\nHost: robot\nConnection: close\n",
            expect="http 404")
    request("step-not-json", *post(step, b"{rgb"))
    request("step-rgb-missing", *post(step, b'{"depth": null}'), gist="rgb")
    request("step-rgb-number", *post(step, b'{"rgb": 7}'), gist="rgb")
    request("step-rgb-bad-base64", *post(step, b'{"rgb": "!!!!"}'), gist="base64")
    request("step-rgb-base64-of-text",
            *post(step, json.dumps({"rgb": base64.b64encode(b"hello").decode()}).encode()))
    request("step-rgb-pixel-bomb",
            *post(step, json.dumps({"rgb": base64.b64encode(png(60000, 60000, rows=b"")).decode()})
                  .encode()))
    bad_crc = bytearray(png_frame)
    bad_crc[40] ^= 1
    request("step-rgb-bad-crc",
            *post(step, json.dumps({"rgb": base64.b64encode(bytes(bad_crc)).decode()}).encode()),
            gist="CRC")
    request("step-depth-format-unknown", *post(step, step_body(depth={"format": "exr", "data": ""})))
    request("step-depth-f32-size-mismatch",
            *post(step, step_body(depth={"format": "f32_m", "width": 4, "height": 4,
                                         "data": base64.b64encode(b"\0" * 12).decode()})))
    request("step-depth-f32-negative-width",
            *post(step, step_body(depth={"format": "f32_m", "width": -4, "height": 4,
                                         "data": ""})))
    request("step-depth-png-8-bit",
            *post(step, step_body(depth={"format": "png16_mm",
                                         "data": base64.b64encode(png(8, 8, 0)).decode()})))
    request("step-pose-short", *post(step, step_body(pose={"camera_to_world": [1.0] * 15})))
    request("step-pose-strings", *post(step, step_body(pose={"camera_to_world": ["a"] * 16})))
    request("step-pose-quaternion-zero",
            *post(step, step_body(pose={"position": [0, 0, 0], "quaternion": [0, 0, 0, 0]})))
    request("step-pose-last-row", *post(step, step_body(pose={"camera_to_world": [1.0] * 16})))
    request("step-intrinsics-fx-zero",
            *post(step, step_body(intrinsics={"fx": 0, "fy": 1, "cx": 1, "cy": 1})))
    request("step-intrinsics-missing-cy",
            *post(step, step_body(intrinsics={"fx": 1, "fy": 1, "cx": 1})))
    boundary = "XyZ"

    def multipart(parts):
        body = b""
        for header, content in parts:
            body += f"--{boundary}\r\n{header}\r\n\r\n".encode() + content + b"\r\n"
        return body + f"--{boundary}--\r\n".encode()

    jpeg = open(os.path.join(HERE, "corpus", "base", "frame.jpg"), "rb").read()
    form = f"multipart/form-data; boundary={boundary}"
    image_part = ('Content-Disposition: form-data; name="image"; filename="rgb_image"\r\n'
                  "Content-Type: image/jpg", jpeg)
    json_part = ('Content-Disposition: form-data; name="json"', b'{"reset": true}')
    request("eval-vln-json-body", *post("/eval_vln", b'{"reset": true}'), expect="http 415",
            gist="expects multipart/form-data")
    request("eval-vln-no-boundary", *post("/eval_vln", multipart([image_part]), "multipart/form-data"))
    request("eval-vln-no-image", *post("/eval_vln", multipart([json_part]), form), gist="image")
    request("eval-vln-json-invalid",
            *post("/eval_vln", multipart([image_part, (json_part[0], b"{reset")]), form))
    request("eval-vln-json-array",
            *post("/eval_vln", multipart([image_part, (json_part[0], b"[1]")]), form))
    request("eval-vln-reset-string",
            *post("/eval_vln", multipart([image_part, (json_part[0], b'{"reset": "yes"}')]), form))
    request("eval-vln-image-text",
            *post("/eval_vln", multipart([(image_part[0], b"hello"), json_part]), form))
    request("eval-vln-image-truncated",
            *post("/eval_vln", multipart([(image_part[0], jpeg[:200]), json_part]), form))
    request("eval-vln-truncated-body",
            *post("/eval_vln", multipart([image_part, json_part])[:-30], form))
    request("eval-vln-instruction-too-long",
            *post("/eval_vln", multipart([image_part, (json_part[0], json.dumps(
                {"reset": True, "instruction": "b" * 5000}).encode())]), form), expect="http 413")


def flag_cases():
    model = "--model {llm} --vision {vision}"
    run = f"run {model} --frames {{frames}} --out {{out}}"
    evaluate = "eval --episodes {base}/episodes.json --gt {base}/episodes_gt.json --out {out}"
    flags = {
        "run-threads-negative": (f"{run} --threads -1", "--threads"),
        "run-threads-huge": (f"{run} --threads 99999999", "--threads"),
        "run-threads-word": (f"{run} --threads many", "--threads"),
        "run-context-zero": (f"{run} --context 0", "--context"),
        "run-context-negative": (f"{run} --context -5", "--context"),
        "run-context-past-model": (f"{run} --context 2000000000", "--context"),
        "run-window-zero": (f"{run} --window 0", "window"),
        "run-memory-frames-negative": (f"{run} --memory-frames -1", "memory"),
        "run-voxel-zero": (f"{run} --voxel 0", "voxel"),
        "run-theta-two": (f"{run} --theta 2", "theta"),
        "run-max-chunk-zero": (f"{run} --max-chunk 0", "chunk"),
        "run-min-chunk-above-max": (f"{run} --min-chunk 4 --max-chunk 2", "chunk"),
        "run-max-new-tokens-zero": (f"{run} --max-new-tokens 0", "max_new_tokens"),
        "run-strategy-unknown": (f"{run} --strategy slow", "strategy"),
        "run-stop-threshold-two": (f"{run} --stop-head {{data}}/reference-model/latte.gguf "
                                   "--stop-threshold 2", "threshold"),
        "run-frames-missing": (f"run {model} --frames {{out}}/none --out {{out}}/s.jsonl", ""),
        "run-out-is-directory": (f"run {model} --frames {{frames}} --out {{base}}", ""),
        "run-model-is-directory": ("run --model {base} --vision {vision} --frames {frames}", ""),
        "run-model-missing": ("run --model {out}/none.gguf --vision {vision} --frames {frames}", ""),
        "eval-agent-unknown": (f"{evaluate} --agent teleport", "teleport"),
        "eval-limit-negative": (f"{evaluate} --agent forward --limit -1", "limit"),
        "eval-shard-past-count": (f"{evaluate} --agent forward --shard 2/2", "shard"),
        "eval-shard-zero-count": (f"{evaluate} --agent forward --shard 0/0", "shard"),
        "eval-shard-word": (f"{evaluate} --agent forward --shard half", "shard"),
        "eval-shard-by-unknown": (f"{evaluate} --agent forward --shard-by room", "shard-by"),
        "eval-driver-no-model": (f"{evaluate} --agent driver", ""),
        "episodes-split-unknown": ("episodes --split val_nowhere --count 2 --out {out}/e.json.gz",
                                   "split"),
        "episodes-count-zero": ("episodes --split val_unseen --count 0 --out {out}.json.gz", "--count"),
        "record-episode-id-absent": ("record --episodes {base}/episodes.json --episode-id 99999 "
                                     "--out {out}", "99999"),
        "record-max-frames-negative": ("record --episodes {base}/episodes.json --episode-id "
                                       "{first_episode} --max-frames -3 --out {out}", "max-frames"),
        "serve-port-too-large": (f"serve {model} --port 70000", "port"),
        "serve-max-body-zero": (f"serve {model} --port 0 --max-body-bytes 0", "max-body-bytes"),
        "serve-public-without-token": (f"serve {model} --host 0.0.0.0 --port 0", "loopback"),
        "serve-max-sessions-zero": (f"serve {model} --port 0 --max-sessions 0", "max-sessions"),
        "unknown-command": ("teleport --now", ""),
        "unknown-flag": (f"{run} --warp-speed", "warp-speed"),
        "encode-no-image": ("encode --vision {vision}", "--image"),
        "inspect-nothing": ("inspect", "files"),
    }
    usage = {"run-threads-word", "run-max-chunk-zero", "run-stop-threshold-two", "unknown-command",
             "unknown-flag", "encode-no-image", "inspect-nothing", "eval-limit-negative",
             "record-max-frames-negative", "run-context-zero", "run-context-negative",
             "run-theta-two", "episodes-count-zero"}  # refused by the command line parser: exit 2
    for name, (command, gist) in flags.items():
        case(f"flags/{name}", command, "exit 2" if name in usage else "exit 1", gist)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--edgevln", required=True, help="the built edgevln executable")
    args = ap.parse_args()
    data = os.path.join(HERE, "..", "..", "data")
    for sub in ("base", "episodes", "ground-truth", "frames", "images", "gguf", "http"):
        shutil.rmtree(os.path.join(CORPUS, sub), ignore_errors=True)
    base_dir = os.path.join(CORPUS, "base")
    os.makedirs(base_dir)
    gz = os.path.join(base_dir, "episodes.json.gz")
    subprocess.run([args.edgevln, "episodes", "--split", "val_unseen", "--count", "2", "--seed",
                    "0", "--out", gz], check=True, stdout=subprocess.DEVNULL)
    base = json.load(gzip.open(gz))
    base_gt = json.load(gzip.open(os.path.join(base_dir, "episodes_gt.json.gz")))
    for p in (gz, os.path.join(base_dir, "episodes_gt.json.gz")):
        os.remove(p)
    write("base/episodes.json", dumps(base))
    write("base/episodes_gt.json", dumps(base_gt))
    frames = os.path.join(base_dir, "frames")
    subprocess.run([args.edgevln, "record", "--episodes", os.path.join(base_dir, "episodes.json"),
                    "--episode-id", str(base["episodes"][0]["episode_id"]), "--max-frames", "3",
                    "--out", frames], check=True, stdout=subprocess.DEVNULL)
    frame_png = open(os.path.join(frames, "frames", "000000.png"), "rb").read()
    from PIL import Image  # the JPEG encoder; the corpus is written once, then checked in
    Image.open(os.path.join(frames, "frames", "000000.png")).save(
        os.path.join(base_dir, "frame.jpg"), quality=90)
    episodes_cases(base, base_gt)
    frames_cases(frames)
    image_cases(frame_png)
    gguf_cases()
    http_cases(frame_png)
    flag_cases()
    # A gist left blank here keeps the one cases.tsv holds (run_corpus.py --fill-gists writes
    # it from a reviewed run).
    table = os.path.join(HERE, "cases.tsv")
    kept = {}
    if os.path.exists(table):
        for line in open(table):
            if not line.startswith("#") and line.strip():
                name, _, expect, gist = line.rstrip("\n").split("\t")
                kept[name] = (expect, gist)
    for i, (name, command, expect, gist) in enumerate(cases):
        if not gist and kept.get(name, ("", ""))[0] == expect:
            cases[i] = (name, command, expect, kept[name][1])
    with open(table, "w") as f:
        f.write("# case\tcommand\texpected\tgist of the message (written by make_corpus.py)\n")
        for row in cases:
            f.write("\t".join(row) + "\n")
    print(f"{len(cases)} cases", file=sys.stderr)


if __name__ == "__main__":
    main()
