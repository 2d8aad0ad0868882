#!/usr/bin/env bash
# install-test.sh BUILD SOURCE CMAKE GENERATOR CXX PKG_CONFIG (tests/install/CMakeLists.txt):
# installs BUILD into a temporary prefix P outside the source tree, then
# - builds examples/ against P with find_package(EdgeVLN) and runs it on P's data;
# - builds it again with `pkg-config --cflags --libs edgevln` (PKG_CONFIG_PATH=P/lib/pkgconfig);
# - runs P/bin/edgevln demo from a folder outside the source tree: it must use P/share/edgevln.
# A passing run removes P; a failing one keeps it and says where.
set -euo pipefail
build=$1 source=$2 cmake=$3 generator=$4 cxx=$5 pkg_config=$6

work=$(mktemp -d "${TMPDIR:-/tmp}/edgevln-install-test.XXXXXX")
work=$(realpath "$work")
trap 'echo "install-test: failed; its files are in $work" >&2' ERR
fail() {
  echo "install-test: $*" >&2
  echo "install-test: its files are in $work" >&2
  exit 1
}
prefix=$work/prefix
data=$prefix/share/edgevln
unset EDGEVLN_DATA_DIR

echo "== cmake --install $build --prefix $prefix"
"$cmake" --install "$build" --prefix "$prefix" >"$work/install.log"
for f in bin/edgevln lib/libedgevln.a include/edgevln/edgevln.h \
  lib/cmake/EdgeVLN/EdgeVLNConfig.cmake lib/cmake/EdgeVLN/EdgeVLNConfigVersion.cmake \
  lib/cmake/EdgeVLN/EdgeVLNTargets.cmake lib/pkgconfig/edgevln.pc \
  share/edgevln/reference-model/llm.gguf share/edgevln/reference-model/vision.gguf \
  share/edgevln/reference-model/latte.gguf share/edgevln/bench-episode/meta.json \
  share/edgevln/bench-episode/poses.jsonl share/edgevln/bench-episode/frames/000000.png; do
  [[ -f $prefix/$f ]] || fail "not installed: $f"
done
ls "$prefix"/lib/lib*.a

frames=(--max-frames 3 --threads 2)
model=("$data/reference-model/vision.gguf" "$data/reference-model/llm.gguf" "$data/bench-episode")
check_actions() {  # FILE: the example printed an action per step and the model calls' chunks
  local n
  n=$(grep -cE '^step +[0-9]+: (STOP|FORWARD|LEFT|RIGHT)' "$1" || true)
  [[ $n -ge 1 ]] || fail "$1: no actions printed"
  grep -qE 'model call .*: (STOP|FORWARD|LEFT|RIGHT)' "$1" || fail "$1: no model call printed"
}

echo "== examples/ with find_package(EdgeVLN), CMAKE_PREFIX_PATH=$prefix"
"$cmake" -S "$source/examples" -B "$work/example" -G "$generator" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_FIND_PACKAGE_NO_PACKAGE_REGISTRY=ON \
  >"$work/example-configure.log"
"$cmake" --build "$work/example" >"$work/example-build.log"
(cd "$work" && "$work/example/drive-frames" "${model[@]}" "${frames[@]}" \
  --stop-head "$data/reference-model/latte.gguf") | tee "$work/example.out"
check_actions "$work/example.out"

echo "== pkg-config --cflags --libs edgevln, PKG_CONFIG_PATH=$prefix/lib/pkgconfig"
flags=$(PKG_CONFIG_PATH=$prefix/lib/pkgconfig "$pkg_config" --cflags --libs edgevln)
echo "$flags"
[[ $flags == *"-ledgevln"* ]] || fail "pkg-config: no -ledgevln in: $flags"
# shellcheck disable=SC2086  # the flags are words
"$cxx" -std=c++17 -O1 "$source/examples/drive-frames.cpp" -o "$work/drive-frames-pc" $flags
(cd "$work" && "$work/drive-frames-pc" "${model[@]}" --max-frames 1 --threads 2) |
  tee "$work/example-pc.out"
check_actions "$work/example-pc.out"

echo "== $prefix/bin/edgevln demo --episodes 2, from $work/run"
mkdir -p "$work/run/demo"
cd "$work/run"
"$prefix/bin/edgevln" demo --help >demo-help.out
grep -qF "$data/reference-model" demo-help.out || fail "demo --help names no $data/reference-model"
# The demo's episodes file first, so that val_unseen is not generated in full.
"$prefix/bin/edgevln" episodes --split val_unseen --count 2 --seed 0 \
  --out demo/val_unseen.json.gz >/dev/null
"$prefix/bin/edgevln" demo --episodes 2 --threads 2 --out demo | tee demo.out
grep -qF "model: $data/reference-model/llm.gguf + $data/reference-model/vision.gguf" demo.out ||
  fail "the demo did not run the installed model ($data/reference-model)"
grep -qF "stop head: $data/reference-model/latte.gguf (latte)" demo.out ||
  fail "the demo did not run the installed stop head"
grep -qF "$source/data" demo.out && fail "the demo used the source tree's data ($source/data)"
grep -qE '^driver +2' demo.out || fail "the demo's summary has no 2-episode driver row"

echo "== $prefix/bin/edgevln synth: the installed Qwen2 tokenizer"
[[ -f "$data/ggml-vocab-qwen2.gguf" ]] || fail "no $data/ggml-vocab-qwen2.gguf installed"
"$prefix/bin/edgevln" synth --help | grep -qF "$data/ggml-vocab-qwen2.gguf" ||
  fail "synth --help names no $data/ggml-vocab-qwen2.gguf"
"$prefix/bin/edgevln" synth --preset tiny --out synth >/dev/null
"$prefix/bin/edgevln" inspect synth/llm.gguf | grep -q "tokenizer" ||
  fail "the installed synth wrote no tokenizer: $("$prefix/bin/edgevln" inspect synth/llm.gguf)"

echo "== the data folder: EDGEVLN_DATA_DIR overrides; none found is a clear error"
if EDGEVLN_DATA_DIR=$work/nowhere "$prefix/bin/edgevln" demo --episodes 1 --out demo \
  >nowhere.out 2>&1; then
  fail "EDGEVLN_DATA_DIR=$work/nowhere: the demo ran"
fi
cat nowhere.out
{ grep -qF "$work/nowhere" nowhere.out && grep -qF EDGEVLN_DATA_DIR nowhere.out; } ||
  fail "EDGEVLN_DATA_DIR=$work/nowhere: unclear error: $(cat nowhere.out)"
mkdir -p "$work/bare/bin"
cp "$prefix/bin/edgevln" "$work/bare/bin/"
if "$work/bare/bin/edgevln" bench --max-frames 1 >bare.out 2>&1; then
  fail "an edgevln without share/edgevln ran bench"
fi
cat bare.out
{ grep -qF "$work/bare/share/edgevln" bare.out && grep -qF EDGEVLN_DATA_DIR bare.out; } ||
  fail "an edgevln without share/edgevln: unclear error: $(cat bare.out)"
EDGEVLN_DATA_DIR=$data "$work/bare/bin/edgevln" demo --help >bare-help.out
grep -qF "$data/reference-model" bare-help.out || fail "EDGEVLN_DATA_DIR=$data: not used"

trap - ERR
cd /
rm -rf "$work"
echo "install-test: passed"
