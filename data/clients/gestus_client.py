#!/usr/bin/env python3
"""A gestus realizer-server client using only the Python standard library.

Connects to `gestus serve`, submits a BML file, and prints a JSON summary once every
block it scheduled has ended: the blocks' start and end times, feedback counts, warnings,
and the frames received (if subscribed). The wire protocol is in the gestus README
("Realizer server protocol"). A server started with a token needs the same token here
(--token, --token-file, or the environment variable GESTUS_TOKEN). A server that refuses
the connection, or closes it, says why: that is printed, and the exit status is 1.

    gestus serve --listen 127.0.0.1:7400 &
    python3 data/clients/gestus_client.py --port 7400 data/bml/demo.xml --frames binary
"""

import argparse
import json
import os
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
        with open(args.token_file, encoding="utf-8") as f:
            return f.readline().rstrip("\r\n")
    return os.environ.get("GESTUS_TOKEN")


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
    ap.add_argument("bml", help="BML file to submit")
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

    with open(args.bml, encoding="utf-8") as f:
        xml = f.read()
    # The character whose frames to subscribe to: the first block's, unless named.
    character = args.character
    if character is None:
        first = ET.fromstring("<r>" + xml.split("?>", 1)[-1] + "</r>").find(".//{*}bml")
        character = (first.get("characterId") if first is not None else None) or "default"

    sock = socket.create_connection((args.host, args.port), timeout=args.timeout)
    kind, payload = recv(sock)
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
        except ConnectionError:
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
