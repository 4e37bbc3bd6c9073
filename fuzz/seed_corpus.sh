#!/usr/bin/env bash
# Builds the seed corpora of the fuzz targets under fuzz/corpus/<target>/ (git-ignored).
#   ply_reader:  the malformed-input cases of tests/malformed/, the regression inputs of
#                tests/fuzz_corpus/ply_reader/, and small excerpts of every scenes/*.ply
#                (a few vertices of every segment, header counts fixed up) in all three
#                encodings, with and without colours, with a double-typed coordinate and
#                with an extra face element.
#   goal_parser: every goal of prompts/goals.jsonl and prompts/paraphrases.jsonl, the
#                regression inputs of tests/fuzz_corpus/goal_parser/ and a few hand-written
#                goals for the constructions the grammar documents.
# Usage: fuzz/seed_corpus.sh   (from anywhere; needs python3). Re-running adds nothing twice:
# files are named by content hash.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
exec python3 - "$root" <<'PY'
import hashlib, json, os, struct, sys, glob

root = sys.argv[1]
out_ply = os.path.join(root, "fuzz", "corpus", "ply_reader")
out_goal = os.path.join(root, "fuzz", "corpus", "goal_parser")
os.makedirs(out_ply, exist_ok=True)
os.makedirs(out_goal, exist_ok=True)

def put(folder, data):
    if isinstance(data, str):
        data = data.encode("utf-8")
    name = hashlib.sha1(data).hexdigest()
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)

def copy_dir(src, dst):
    for p in sorted(glob.glob(os.path.join(src, "*"))):
        if os.path.isfile(p):
            with open(p, "rb") as f:
                put(dst, f.read())

# ---------- PLY ----------
copy_dir(os.path.join(root, "tests", "malformed"), out_ply)
copy_dir(os.path.join(root, "tests", "fuzz_corpus", "ply_reader"), out_ply)

FMT = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
       "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
       "float": "f", "float32": "f", "double": "d", "float64": "d"}

def read_scene(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    fmt = next(l.split()[1] for l in header if l.startswith("format"))
    comments = [l for l in header if l.startswith("comment")]
    count = int(next(l.split()[2] for l in header if l.startswith("element vertex")))
    props = [(l.split()[1], l.split()[2]) for l in header if l.startswith("property")]
    body = data[end:]
    rows = []
    if fmt == "ascii":
        for line in body.decode().splitlines()[:count]:
            rows.append([float(v) if t in ("float", "double") else int(v) for (t, _), v in zip(props, line.split())])
    else:
        e = "<" if fmt == "binary_little_endian" else ">"
        rec = e + "".join(FMT[t] for t, _ in props)
        size = struct.calcsize(rec)
        for i in range(count):
            rows.append(list(struct.unpack_from(rec, body, i * size)))
    return comments, props, rows

def excerpt(rows, props, per_segment=3):
    seg = [n for _, n in props].index("segment")
    seen, out = {}, []
    for r in rows:
        k = r[seg]
        if seen.get(k, 0) < per_segment:
            seen[k] = seen.get(k, 0) + 1
            out.append(r)
    return out

def write(comments, props, rows, fmt, extra_elements=""):
    head = ["ply", f"format {fmt} 1.0"] + comments + [f"element vertex {len(rows)}"]
    head += [f"property {t} {n}" for t, n in props]
    head = "\n".join(head) + "\n" + extra_elements + "end_header\n"
    if fmt == "ascii":
        body = "".join(" ".join(repr(v) if isinstance(v, float) else str(v) for v in r) + "\n" for r in rows)
        return (head + body).encode()
    e = "<" if fmt == "binary_little_endian" else ">"
    rec = e + "".join(FMT[t] for t, _ in props)
    return head.encode() + b"".join(struct.pack(rec, *r) for r in rows)

for path in sorted(glob.glob(os.path.join(root, "scenes", "*.ply"))):
    comments, props, rows = read_scene(path)
    small = excerpt(rows, props)
    names = [n for _, n in props]
    plain = [i for i, n in enumerate(names) if n not in ("red", "green", "blue")]
    variants = [
        (props, small),
        ([props[i] for i in plain], [[r[i] for i in plain] for r in small]),
        ([("double" if n in ("x", "y", "z") else t, n) for t, n in props], small),
    ]
    for p, r in variants:
        for fmt in ("ascii", "binary_little_endian", "binary_big_endian"):
            put(out_ply, write(comments, p, r, fmt))
    # An extra face element after the vertices (skipped by the reader).
    face_ascii = write(comments, props, small, "ascii", "element face 1\nproperty list uchar int vertex_indices\n") + b"3 0 1 2\n"
    put(out_ply, face_ascii)
    face_bin = write(comments, props, small, "binary_little_endian", "element face 1\nproperty list uchar int vertex_indices\n")
    put(out_ply, face_bin + bytes([3]) + struct.pack("<3i", 0, 1, 2))
    # Header only, no vertices.
    put(out_ply, write(comments, props, [], "ascii"))

# ---------- goals ----------
copy_dir(os.path.join(root, "tests", "fuzz_corpus", "goal_parser"), out_goal)
for name in ("goals.jsonl", "paraphrases.jsonl"):
    for line in open(os.path.join(root, "prompts", name), encoding="utf-8"):
        line = line.strip()
        if line:
            put(out_goal, json.loads(line)["goal"])
for g in [
    "mustard left of can", "all cans left of the mug", "both boxes behind the banana",
    "the mug between the banana and the sugar box", "banana on the top shelf",
    "mustard on the 2nd shelf", "bleach on the left side of the shelf",
    "the soup and the meat next to each other", "mustard not near the mug",
    "banana above the mug, then it right of the cracker box", "mug left of mug",
    "the can left of the box", "mustard left of", "", "   ", "please", "Put the mustard bottle to the right of the mug; the banana in front of it.",
    "soup left of mug and mug left of soup", "the wood block on top of the foam brick",
    "MUSTARD LEFT OF CAN!!!", "moutarde à gauche de la soupe", "芥末在汤的左边",
]:
    put(out_goal, g)

print(f"ply_reader: {len(os.listdir(out_ply))} files in {out_ply}")
print(f"goal_parser: {len(os.listdir(out_goal))} files in {out_goal}")
PY
