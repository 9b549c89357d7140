"""Reads a BVH with bvhio and prints the largest distance (metres) between bvhio's world
joint positions and the JSON frames written alongside it. Usage: bvhio_check.py BVH JSON"""
import json
import sys

import bvhio

root = bvhio.readAsHierarchy(sys.argv[1])
frames = json.load(open(sys.argv[2]))
names = frames["joints"]
worst = 0.0
count = len(frames["frames"])
for f in range(0, count, max(1, count // 25)):
    root.loadPose(f)
    for joint, _index, _depth in root.layout():
        p = joint.PositionWorld
        w = frames["frames"][f]["world"][names.index(joint.Name)]
        worst = max(worst, ((p.x - w[0]) ** 2 + (p.y - w[1]) ** 2 + (p.z - w[2]) ** 2) ** 0.5)
print(worst)
