#!/usr/bin/env python3
"""A gestus realizer-server client using only the Python standard library.

Connects to `gestus serve`, submits a BML file (`-` for stdin), and prints a JSON summary
once every block it scheduled has ended: the blocks' start and end times, feedback
counts, warnings, and the frames received (if subscribed). The file is decoded as gestus
decodes it: by its byte-order mark, else in the encoding its XML declaration names
(UTF-8 without one). The wire protocol is in the gestus README ("Realizer server
protocol"). A server started with a token needs the same token here (--token,
--token-file, or the environment variable GESTUS_TOKEN). What goes wrong (a file that
cannot be read or decoded, BML the server cannot parse, no server to connect to, a server
that refuses the connection or closes it, with its reason) is one line on stderr, and the
exit status is 1.

    gestus serve --listen 127.0.0.1:7400 &
    python3 data/clients/gestus_client.py --port 7400 data/bml/demo.xml --frames binary
"""

import argparse
import codecs
import json
import os
import re
import socket
import struct
import sys
import xml.etree.ElementTree as ET

FRAME_HEADER = struct.Struct("<IIfI")  # handle, frame, time, joints


def send(sock, request):
    """One request: u32 big-endian length, b'J', JSON."""
    body = b"J" + json.dumps(request).encode()
    sock.sendall(struct.pack(">I", len(body)) + body)


def recv_exact(sock, n):
    data = bytearray()
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("server closed the connection")
        data.extend(chunk)
    return bytes(data)


def recv(sock):
    """One message: (type character, payload bytes)."""
    (length,) = struct.unpack(">I", recv_exact(sock, 4))
    body = recv_exact(sock, length)
    return chr(body[0]), body[1:]


def token_of(args):
    """The token from --token, --token-file or GESTUS_TOKEN, or None."""
    if args.token is not None:
        return args.token
    if args.token_file is not None:
        try:
            with open(args.token_file, encoding="utf-8") as f:
                return f.readline().rstrip("\r\n")
        except (OSError, UnicodeDecodeError) as e:
            sys.exit(f"{args.token_file}: {getattr(e, 'strerror', None) or e}")
    return os.environ.get("GESTUS_TOKEN")


DECLARATION = re.compile(rb"""\s*<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._:-]+)["']""")


def decode_bml(data, name):
    """The text of a BML file's bytes, decoded as gestus decodes files: by a byte-order
    mark, as UTF-16 by its first characters, else in the encoding the XML declaration
    names (a declared UTF-16 without those is read as UTF-8), else as UTF-8."""
    for bom, encoding in [(codecs.BOM_UTF8, "utf-8"), (codecs.BOM_UTF16_LE, "utf-16-le"),
                          (codecs.BOM_UTF16_BE, "utf-16-be")]:
        if data.startswith(bom):
            data, declared = data[len(bom):], encoding
            break
    else:
        declared = {b"<\0?\0": "utf-16-le", b"\0<\0?": "utf-16-be"}.get(data[:4])
    if declared is None:
        match = DECLARATION.match(data)
        declared = match.group(1).decode() if match else "utf-8"
        if declared.lower().startswith("utf-16"):
            declared = "utf-8"
    try:
        codec = codecs.lookup(declared).name
    except LookupError:
        sys.exit(f"{name}: encoding {declared!r} is not one Python reads")
    # gestus reads labels as WHATWG does: ISO-8859-1 and US-ASCII name windows-1252.
    codec = {"latin-1": "cp1252", "ascii": "cp1252"}.get(codec, codec)
    try:
        return data.decode(codec)
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        column = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        sys.exit(f"{name}:{line}:{column}: byte 0x{data[e.start]:02X} is not valid {declared}")


def read_bml(path):
    """The BML file at `path` (`-`: stdin) as text, and its name for messages."""
    name = "<stdin>" if path == "-" else path
    try:
        if path == "-":
            data = sys.stdin.buffer.read()
        else:
            with open(path, "rb") as f:
                data = f.read()
    except OSError as e:
        sys.exit(f"{name}: cannot read: {e.strerror}")
    return decode_bml(data, name), name


def first_character(xml):
    """The characterId of the document's first block, or None (also where it does not
    parse here: the server says why)."""
    body = re.sub(r"^\s*<\?xml.*?\?>", "", xml, count=1, flags=re.S)
    try:
        first = ET.fromstring("<r>" + body + "</r>").find(".//{*}bml")
    except ET.ParseError:
        return None
    return first.get("characterId") if first is not None else None


def warning_text(payload):
    """The text of a warning feedback message, in either encoding."""
    text = payload.decode(errors="replace")
    try:
        return json.loads(text).get("text", text)
    except ValueError:
        root = ET.fromstring(text)
        return root.text or text


def feedback_of(payload, fmt):
    """A feedback message as a dict with at least kind and id, whatever its encoding."""
    if fmt == "json":
        return json.loads(payload)
    root = ET.fromstring(payload)
    tag = root.tag.split("}")[-1]
    kind = {"warningFeedback": "warning", "predictionFeedback": "prediction"}.get(tag, tag)
    if kind == "prediction":
        block = root[0]
        return {"kind": kind, "id": block.get("id"), "end": float(block.get("globalEnd"))}
    fb = {"kind": kind, "id": root.get("id"), "type": root.get("type"), "text": root.text}
    if root.get("globalTime") is not None:
        fb["time"] = float(root.get("globalTime"))
    return fb


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bml", help="BML file to submit (- for stdin)")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--character", help="character to drive (default: the blocks' characterId)")
    ap.add_argument("--frames", choices=["none", "bap", "binary"], default="none")
    ap.add_argument("--feedback", choices=["xml", "json"], default="xml")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds without a message")
    ap.add_argument("--token", help="the server's token (visible to other users: prefer a file)")
    ap.add_argument("--token-file", help="a file holding the server's token (first line)")
    args = ap.parse_args()
    token = token_of(args)

    xml, name = read_bml(args.bml)
    # The character whose frames to subscribe to: the first block's, unless named.
    character = args.character or first_character(xml) or "default"

    try:
        sock = socket.create_connection((args.host, args.port), timeout=args.timeout)
        kind, payload = recv(sock)
    except OSError as e:
        sys.exit(f"cannot connect to {args.host}:{args.port}: {e.strerror or e}")
    if kind != "I":
        sys.exit(f"refused by the server: {warning_text(payload)}")
    welcome = json.loads(payload)
    hello = {"op": "hello", "feedback": args.feedback}
    if token is not None:
        hello["token"] = token
    elif welcome.get("token"):
        sys.exit("the server needs a token (--token, --token-file or GESTUS_TOKEN)")
    requests = [hello]
    if args.frames != "none":
        requests.append({"op": "subscribe", "character": character, "frames": args.frames})
    request = {"op": "bml", "xml": xml}
    if args.character:
        request["character"] = args.character
    requests += [request, {"op": "ping", "token": "submitted"}]
    try:
        for r in requests:
            send(sock, r)
    except ConnectionError:
        pass  # refused: the server's reason is read below

    blocks, warnings, counts = {}, [], {}
    frames, channels, last_frame, gaps = 0, None, None, 0
    submitted = False
    while not submitted or any("end" not in b for b in blocks.values()):
        try:
            kind, payload = recv(sock)
        except socket.timeout:
            sys.exit(f"no message from the server in {args.timeout} s")
        except OSError:
            last = warnings[-1]["text"] if warnings else "no reason given"
            sys.exit(f"the server closed the connection: {last}")
        if kind == "I":
            info = json.loads(payload)
            submitted = submitted or info.get("token") == "submitted"
        elif kind == "F":
            fb = feedback_of(payload, args.feedback)
            counts[fb["kind"]] = counts.get(fb["kind"], 0) + 1
            if fb["kind"] == "warning":
                warnings.append({"id": fb["id"], "type": fb.get("type"), "text": fb.get("text")})
                if fb["id"] == "bml" and fb.get("type") == "PARSING_FAILURE":
                    # Where the server found the document broken (in an XML warning's text).
                    text = fb.get("text") or ""
                    if "line" in fb:
                        text = f"{fb['line']}:{fb['column']}: {text}"
                    sep = "" if re.match(r"\d+:\d+: ", text) else " "
                    sys.exit(f"{name}:{sep}{text}")
            elif fb["kind"] == "prediction":
                blocks.setdefault(fb["id"], {})
            elif fb["kind"] == "blockProgress":
                block, _, sync = fb["id"].rpartition(":")
                blocks.setdefault(block, {})[sync] = fb["time"]
        elif kind in "RP":
            if kind == "R":
                _, number, _, channels = FRAME_HEADER.unpack_from(payload)  # joints
            else:
                header, mask, _ = payload.decode().split("\n", 2)
                number = int(header.split()[1])
                channels = mask.count("1")  # masked BAPs
            if last_frame is not None and number != last_frame + 1:
                gaps += 1
            last_frame = number
            frames += 1
    sock.close()
    json.dump({"fps": welcome["fps"], "blocks": blocks, "feedback": counts, "warnings": warnings,
               "frames": frames, "frame_gaps": gaps, "channels": channels}, sys.stdout)
    print()


if __name__ == "__main__":
    main()
