#!/usr/bin/python3
"""Writes ROS1 test bags from a TUM-layout dataset with the official rosbag Python API.

    make_bags.py DATASET_DIR OUT_DIR [--max-frames N]

The bags carry the same frames and poses as the dataset, so `racer replay` of a bag must give
the same detections as `racer replay` of the dataset:

  depth16.bag          16UC1 depth in mm, CameraInfo, PoseStamped (uncompressed), plus an
                       unrelated /diagnostics topic
  depth32_odom_bz2.bag 32FC1 depth in m, CameraInfo, nav_msgs/Odometry, bz2 chunks
  depth16_lz4.bag      as depth16.bag, lz4 chunks
  bad_frames.bag       as depth16.bag, but message 1 is rgb8, message 2 has the wrong size and
                       message 3 has too little data (3 frames to skip, the rest usable)

Runs with Debian's python3-rosbag and python3-{sensor,geometry,nav}-msgs only (no numpy): the
16-bit PNGs are decoded here (zlib + the five PNG row filters).
"""
import argparse
import os
import struct
import sys
import zlib

import rosbag
import rospy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

DEPTH16 = '/camera/depth/image_rect_raw'
DEPTH32 = '/camera/depth/image'
INFO = '/camera/depth/camera_info'
POSE = '/body/pose'
ODOM = '/odom'


def read_png16(path):
    """(width, height, list of rows of uint16) of a 16-bit single-channel PNG."""
    data = open(path, 'rb').read()
    if data[:8] != b'\x89PNG\r\n\x1a\n':
        raise ValueError(path + ': not a PNG')
    pos, idat, ihdr = 8, [], None
    while pos < len(data):
        length, kind = struct.unpack('>I4s', data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b'IHDR':
            ihdr = struct.unpack('>IIBBBBB', body)
        elif kind == b'IDAT':
            idat.append(body)
        elif kind == b'IEND':
            break
        pos += 12 + length
    width, height, bit_depth, color, _, _, interlace = ihdr
    if bit_depth != 16 or color != 0 or interlace != 0:
        raise ValueError(path + ': expected a 16-bit grey, non-interlaced PNG')
    raw = zlib.decompress(b''.join(idat))
    bpp, stride = 2, 2 * width
    prev = bytearray(stride)
    rows = []
    for r in range(height):
        f = raw[r * (stride + 1)]
        line = bytearray(raw[r * (stride + 1) + 1:(r + 1) * (stride + 1)])
        if f == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xff
        elif f == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 0xff
        elif f == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xff
        elif f == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 0xff
        elif f != 0:
            raise ValueError(path + ': bad PNG filter %d' % f)
        rows.append(list(struct.unpack('>%dH' % width, bytes(line))))
        prev = line
    return width, height, rows


def read_camera(path):
    cam = {}
    for line in open(path):
        line = line.split('#')[0]
        if ':' in line:
            key, value = line.split(':', 1)
            try:
                cam[key.strip()] = float(value)
            except ValueError:
                pass
    return cam


def stamp(text):
    """Exact ros Time from a decimal timestamp string (no float rounding of the seconds)."""
    secs, _, frac = text.partition('.')
    return rospy.Time(int(secs), int((frac + '000000000')[:9]))


def receive_time(t):
    """Bag record time: the stamp, but at least 1 ns (rosbag C++ drops index entries below
    ros::TIME_MIN, and simulated datasets start at t = 0); readers use the header stamp."""
    return t if t > rospy.Time(0, 0) else rospy.Time(0, 1)


def read_list(path):
    rows = []
    for line in open(path):
        s = line.strip()
        if s and not s.startswith('#'):
            rows.append(s.split())
    return rows


def camera_info(cam, t):
    m = CameraInfo()
    m.header.stamp = t
    m.header.frame_id = 'camera_depth_optical_frame'
    m.width, m.height = int(cam['width']), int(cam['height'])
    m.distortion_model = 'plumb_bob'
    m.D = [0.0] * 5
    m.K = [cam['fx'], 0, cam['cx'], 0, cam['fy'], cam['cy'], 0, 0, 1]
    m.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    m.P = [cam['fx'], 0, cam['cx'], 0, 0, cam['fy'], cam['cy'], 0, 0, 0, 1, 0]
    return m


def image16(width, height, rows_mm, t):
    m = Image()
    m.header.stamp = t
    m.header.frame_id = 'camera_depth_optical_frame'
    m.width, m.height, m.encoding, m.is_bigendian, m.step = width, height, '16UC1', 0, 2 * width
    m.data = b''.join(struct.pack('<%dH' % width, *r) for r in rows_mm)
    return m


def image32(width, height, rows_m, t):
    m = Image()
    m.header.stamp = t
    m.width, m.height, m.encoding, m.is_bigendian, m.step = width, height, '32FC1', 0, 4 * width
    m.data = b''.join(struct.pack('<%df' % width, *r) for r in rows_m)
    return m


def pose_fields(target, values):
    tx, ty, tz, qx, qy, qz, qw = [float(v) for v in values]
    target.position.x, target.position.y, target.position.z = tx, ty, tz
    target.orientation.x, target.orientation.y = qx, qy
    target.orientation.z, target.orientation.w = qz, qw


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('dataset')
    ap.add_argument('out')
    ap.add_argument('--max-frames', type=int, default=0, help='0: all frames')
    args = ap.parse_args()
    cam = read_camera(os.path.join(args.dataset, 'camera.yaml'))
    scale = cam.get('depth_scale', 1000.0)
    frames = read_list(os.path.join(args.dataset, 'depth.txt'))
    frames.sort(key=lambda r: float(r[0]))
    if args.max_frames > 0:
        frames = frames[:args.max_frames]
    poses = read_list(os.path.join(args.dataset, 'groundtruth.txt'))
    t_lo, t_hi = float(frames[0][0]) - 0.1, float(frames[-1][0]) + 0.1
    poses = [p for p in poses if t_lo <= float(p[0]) <= t_hi]
    os.makedirs(args.out, exist_ok=True)

    decoded = []
    for ts, name in frames:
        w, h, rows = read_png16(os.path.join(args.dataset, name))
        if (w, h) != (int(cam['width']), int(cam['height'])):
            sys.exit('%s: %dx%d, camera.yaml says %dx%d' % (name, w, h, cam['width'], cam['height']))
        decoded.append((stamp(ts), w, h, rows))

    def write(path, compression, depth_topic, float_depth, odometry, corrupt=False):
        with rosbag.Bag(path, 'w', compression=compression) as bag:
            t0 = decoded[0][0]
            bag.write(INFO, camera_info(cam, t0), receive_time(t0))
            bag.write('/diagnostics', String(data='racer test bag'), receive_time(t0))
            for values in poses:
                t = stamp(values[0])
                if odometry:
                    m = Odometry()
                    m.header.stamp, m.header.frame_id, m.child_frame_id = t, 'world', 'body'
                    pose_fields(m.pose.pose, values[1:8])
                    bag.write(ODOM, m, receive_time(t))
                else:
                    m = PoseStamped()
                    m.header.stamp, m.header.frame_id = t, 'world'
                    pose_fields(m.pose, values[1:8])
                    bag.write(POSE, m, receive_time(t))
            for k, (t, w, h, rows) in enumerate(decoded):
                if float_depth:
                    # The same float division as the TUM reader: units / depth_scale.
                    msg = image32(w, h, [[u / scale for u in r] for r in rows], t)
                else:
                    msg = image16(w, h, [[int(round(u * 1000.0 / scale)) for u in r] for r in rows], t)
                if corrupt and k == 1:
                    msg.encoding = 'rgb8'
                elif corrupt and k == 2:
                    msg.width, msg.step = w // 2, w  # claims half the width: wrong size
                    msg.data = msg.data[:w * h]
                elif corrupt and k == 3:
                    msg.data = msg.data[:len(msg.data) // 2]  # too little data for step * height
                bag.write(depth_topic, msg, receive_time(t))

    write(os.path.join(args.out, 'depth16.bag'), 'none', DEPTH16, False, False)
    write(os.path.join(args.out, 'depth32_odom_bz2.bag'), 'bz2', DEPTH32, True, True)
    write(os.path.join(args.out, 'depth16_lz4.bag'), 'lz4', DEPTH16, False, False)
    write(os.path.join(args.out, 'bad_frames.bag'), 'none', DEPTH16, False, False, corrupt=True)
    print('make_bags: %d frames, %d poses -> %s' % (len(decoded), len(poses), args.out))


if __name__ == '__main__':
    main()
