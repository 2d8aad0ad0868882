#!/usr/bin/env python3
"""Replays the regression corpus (cases.tsv, written by make_corpus.py) against the built
`edgevln`: every malformed file, request and flag must get its expected exit status or HTTP
status, a message holding the expected gist, within a time limit, and no crash or sanitizer
report. `--show` prints what each case got instead of checking it."""
import argparse
import concurrent.futures
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "data"))


def read_cases(pattern):
    cases = []
    with open(os.path.join(HERE, "cases.tsv")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            name, command, expect, gist = line.rstrip("\n").split("\t")
            if re.search(pattern, name):
                cases.append((name, command, expect, gist))
    return cases


class Layout:
    """Where each key's value and each tensor's info and data lie in a base file, found once
    with gguf-py (llama.cpp's own reader, independent of EdgeVLN's GGUF code): parsing a
    tokenizer's 150k strings takes seconds, an edit is a write at an offset."""
    def __init__(self, path, gguf):
        reader = gguf.GGUFReader(path, "r")
        self.values, self.tensors = {}, {}
        for key, field in reader.fields.items():
            offsets, at = [], field.offset
            for part in field.parts:
                offsets.append(at)
                at += part.nbytes
            self.values[key] = [(offsets[i], field.parts[i].dtype.str, field.parts[i].nbytes)
                                for i in field.data]
        for tensor in reader.tensors:
            parts, at, offsets = tensor.field.parts, tensor.field.offset, []
            for part in parts:  # name length, name, n_dims, dims, type, data offset
                offsets.append(at)
                at += part.nbytes
            self.tensors[tensor.name] = {"type": (offsets[4], "<u4"), "dim0": (offsets[3], "<u8"),
                                         "offset": (offsets[5], "<u8"),
                                         "data": int(tensor.data_offset)}


LAYOUTS, LAYOUTS_LOCK = {}, threading.Lock()


def apply_recipe(recipe_path, out_path, gguf):
    import numpy as np
    recipe = json.load(open(recipe_path))
    base = recipe["base"].replace("{data}", DATA)
    with LAYOUTS_LOCK:
        if base not in LAYOUTS:
            LAYOUTS[base] = Layout(base, gguf)
        layout = LAYOUTS[base]
    shutil.copyfile(base, out_path)
    with open(out_path, "r+b") as f:
        def put(offset, dtype, value):
            f.seek(offset)
            f.write(np.array([value], dtype=dtype).tobytes())
        for key, value in recipe.get("set", {}).items():
            for offset, dtype, nbytes in layout.values[key]:
                if dtype == "|u1":  # a string's bytes
                    encoded = value.encode()
                    assert len(encoded) == nbytes, f"{recipe_path}: same-length strings only"
                    f.seek(offset)
                    f.write(encoded)
                else:
                    put(offset, dtype, float(value) if isinstance(value, str) else value)
        for name, edits in recipe.get("tensor", {}).items():
            for what, value in edits.items():
                put(*layout.tensors[name][what], value)
        for name, edit in recipe.get("data", {}).items():
            f.seek(layout.tensors[name]["data"] + edit["offset"])
            f.write(bytes.fromhex(edit["hex"]))
        for offset, hexbytes in recipe.get("bytes", {}).items():
            f.seek(int(offset))
            f.write(bytes.fromhex(hexbytes))
    if "truncate" in recipe:
        os.truncate(out_path, recipe["truncate"])


def gist_of(output):
    """The message of an error, without the file names before it: what --fill-gists records."""
    match = re.search(r'"error":"(.*?)"}', output)
    if match:
        text = match.group(1)
    else:
        line = next((l for l in output.splitlines() if l.startswith("error: ")), "")
        parts = line[len("error: "):].split(": ")
        while len(parts) > 1 and re.search(r"/|\.(json|gz|gguf|png|jsonl)$", parts[0]):
            parts.pop(0)
        text = ": ".join(parts)
    if len(text) > 70:
        text = text[:70].rsplit(" ", 1)[0]
    return text.replace("\t", " ")


def substitute(command, values):
    for key, value in values.items():
        command = command.replace("{" + key + "}", value)
    return command


def outcome_of_cli(edgevln, case, scratch, gguf, timeout):
    name, command, _, _ = case
    work = os.path.join(scratch, name.replace("/", "_").replace("#", "_"))
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    source = os.path.join(CORPUS, name.split("#")[0])
    if name.startswith("gguf/"):
        source_file = os.path.join(work, "edited.gguf")
        apply_recipe(source, source_file, gguf)
        source = source_file
    base = os.path.join(CORPUS, "base")
    first_episode = str(json.load(open(os.path.join(base, "episodes.json")))["episodes"][0]
                        ["episode_id"])
    argv = substitute(command, {
        "input": source, "out": os.path.join(work, "out"), "base": base, "data": DATA,
        "llm": os.path.join(DATA, "reference-model", "llm.gguf"),
        "vision": os.path.join(DATA, "reference-model", "vision.gguf"),
        "frames": os.path.join(base, "frames"), "first_episode": first_episode}).split()
    start = time.monotonic()
    try:
        done = subprocess.run([edgevln, *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              stdin=subprocess.DEVNULL, timeout=timeout)
        status, output = done.returncode, done.stdout.decode(errors="replace")
    except subprocess.TimeoutExpired as e:
        status, output = "timeout", (e.stdout or b"").decode(errors="replace")
    seconds = time.monotonic() - start
    shutil.rmtree(work, ignore_errors=True)
    if isinstance(status, int) and status < 0:
        status = f"signal {-status}"
    return (f"exit {status}" if isinstance(status, int) else str(status)), output, seconds


class Server:
    def __init__(self, edgevln):
        reference = os.path.join(DATA, "reference-model")
        self.process = subprocess.Popen(
            [edgevln, "serve", "--model", os.path.join(reference, "llm.gguf"), "--vision",
             os.path.join(reference, "vision.gguf"), "--port", "0", "--instruction", "go",
             "--read-timeout", "2", "--max-body-bytes", "1048576", "--threads", "1"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        banner = self.process.stdout.readline().decode()
        match = re.search(r"listening on http://127\.0\.0\.1:(\d+)", banner)
        if not match:
            raise RuntimeError(f"serve did not start: {banner}{self.process.stdout.read().decode()}")
        self.port = int(match.group(1))
        body = b'{"instruction": "go"}'
        status, reply = self.send(b"POST /v1/sessions HTTP/1.1\r\nHost: robot\r\nContent-Type: "
                                  b"application/json\r\nContent-Length: %d\r\nConnection: close"
                                  b"\r\n\r\n%s" % (len(body), body))
        assert status == 201, (status, reply)
        self.session = json.loads(reply)["session"]

    def send(self, request):
        with socket.create_connection(("127.0.0.1", self.port), timeout=20) as s:
            s.sendall(request)
            reply = b""
            try:
                while True:
                    chunk = s.recv(65536)
                    if not chunk:
                        break
                    reply += chunk
                    head, _, body = reply.partition(b"\r\n\r\n")
                    length = re.search(rb"(?i)content-length: *(\d+)", head)
                    if length and len(body) >= int(length.group(1)):
                        break
            except (ConnectionResetError, socket.timeout):
                pass
        head, _, body = reply.partition(b"\r\n\r\n")
        match = re.match(rb"HTTP/1\.[01] (\d{3})", head)
        return (int(match.group(1)) if match else None), body.decode(errors="replace")

    def stop(self):
        self.process.send_signal(signal.SIGTERM)
        output = self.process.communicate(timeout=30)[0].decode(errors="replace")
        return self.process.returncode, output


def outcome_of_request(server, case):
    raw = open(os.path.join(CORPUS, case[0]), "rb").read()
    raw = raw.replace(b"{session}", server.session.encode())
    head, _, body = raw.partition(b"\r\n\r\n")
    head = head.replace(b"{length}", str(len(body)).encode())
    start = time.monotonic()
    status, reply = server.send(head + b"\r\n\r\n" + body)
    return f"http {status}", reply, time.monotonic() - start


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--edgevln", required=True)
    ap.add_argument("--gguf-py", required=True, help="llama.cpp's gguf-py folder")
    ap.add_argument("--work", required=True, help="scratch folder")
    ap.add_argument("--only", default="", help="regular expression over case names")
    ap.add_argument("--timeout", type=float, default=120)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--show", action="store_true")
    ap.add_argument("--fill-gists", action="store_true",
                    help="write the message of each passing case with a blank gist into cases.tsv")
    args = ap.parse_args()
    sys.path.insert(0, args.gguf_py)
    import gguf

    cases = read_cases(args.only)
    os.makedirs(args.work, exist_ok=True)
    results = {}
    cli = [c for c in cases if c[1] != "serve"]
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(outcome_of_cli, args.edgevln, c, args.work, gguf, args.timeout): c
                   for c in cli}
        http = [c for c in cases if c[1] == "serve"]
        if http:
            server = Server(args.edgevln)
            for c in http:
                results[c[0]] = outcome_of_request(server, c)
            health = server.send(b"GET /health HTTP/1.1\r\nHost: robot\r\nConnection: close\r\n\r\n")
            server_exit = server.stop()
        for future in concurrent.futures.as_completed(futures):
            results[futures[future][0]] = future.result()

    failures, filled = [], {}
    for name, command, expect, gist in cases:
        got, output, seconds = results[name]
        problems = []
        if got != expect:
            problems.append(f"got {got}, expected {expect}")
        if re.search(r"Sanitizer|runtime error:|GGML_ASSERT|terminate called", output):
            problems.append("crash or sanitizer report")
        if expect.startswith("exit") and expect != "exit 0" and "error: " not in output:
            problems.append('no "error: " line')
        if gist and gist not in output:
            problems.append(f"message lacks {gist!r}")
        first = next((line for line in output.splitlines() if "error" in line), output[:200])
        if args.show:
            print(f"{name}\t{got}\t{seconds:.1f}s\t{first.strip()[:220]}")
        if not problems and not gist and expect != "exit 0" and args.fill_gists:
            filled[name] = gist_of(output)
        if problems:
            failures.append(f"{name}: {'; '.join(problems)}\n    {command}\n    {output.strip()[:600]}")
    if any(c[1] == "serve" for c in cases):
        if health[0] != 200:
            failures.append(f"serve: /health answered {health[0]} after the requests")
        if server_exit[0] != 0:
            failures.append(f"serve: exit {server_exit[0]} on SIGTERM\n{server_exit[1][-2000:]}")
    def kind(expect):
        if expect.startswith("http"):
            return "HTTP " + expect.split()[1]
        return "accepted" if expect == "exit 0" else "refused"
    counts = {}
    for _, _, expect, _ in cases:
        counts[kind(expect)] = counts.get(kind(expect), 0) + 1
    print(f"{len(cases)} cases ({', '.join(f'{v} {k}' for k, v in sorted(counts.items()))}), "
          f"{len(failures)} failed")
    for f in failures:
        print("FAIL " + f)
    if filled:
        table = os.path.join(HERE, "cases.tsv")
        lines = open(table).read().splitlines(keepends=True)
        with open(table, "w") as out:
            for line in lines:
                fields = line.rstrip("\n").split("\t")
                if not line.startswith("#") and fields[0] in filled:
                    fields[3] = filled[fields[0]]
                    line = "\t".join(fields) + "\n"
                out.write(line)
        print(f"filled {len(filled)} gists in {table}")
    return 1 if failures and not args.show else 0


if __name__ == "__main__":
    sys.exit(main())
