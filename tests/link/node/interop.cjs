#!/usr/bin/env node
// Cross-check of racer::link against an independent MAVLink implementation (node-mavlink).
//
//   node interop.cjs decode FRAMES.bin EXPECTED.json
//     Splits FRAMES.bin with node-mavlink (which verifies each checksum with its own CRC_EXTRA
//     table), recomputes every checksum, decodes every message and compares the header and
//     every field of the message definition with EXPECTED.json (written by racer).
//   node interop.cjs encode OUT.bin VALUES.json
//     Encodes HEARTBEAT and ODOMETRY with node-mavlink (MAVLink 2) into OUT.bin and writes the
//     values (float fields rounded to float32, as on the wire) to VALUES.json for racer.
'use strict';
const fs = require('fs');
const { Readable } = require('stream');
const mavlink = require('node-mavlink');

const REGISTRY = { ...mavlink.minimal.REGISTRY, ...mavlink.common.REGISTRY };

function fail(message) {
  console.error('interop: ' + message);
  process.exit(1);
}

// racer writes 64-bit integers as strings and NaN as null (JSON has neither).
function sameValue(expected, actual, type) {
  if (expected === null) return type.startsWith('float') && Number.isNaN(actual);
  if (type.startsWith('uint64_t') || type.startsWith('int64_t')) return BigInt(expected) === actual;
  if (type.startsWith('float')) return Math.fround(expected) === actual;
  return expected === actual;
}

async function decode(framesPath, expectedPath) {
  const expected = JSON.parse(fs.readFileSync(expectedPath, 'utf8'));
  let crcErrors = 0;
  const splitter = new mavlink.MavLinkPacketSplitter({}, { onCrcError: () => { crcErrors++; } });
  const reader = Readable.from([fs.readFileSync(framesPath)])
    .pipe(splitter)
    .pipe(new mavlink.MavLinkPacketParser());
  const packets = [];
  for await (const packet of reader) packets.push(packet);
  if (crcErrors !== 0 || splitter.invalidPackages !== 0) fail(`${crcErrors} CRC errors`);
  if (splitter.unknownPackagesCount !== undefined && splitter.unknownPackagesCount !== 0)
    fail(`${splitter.unknownPackagesCount} unknown packets`);
  if (packets.length !== expected.length)
    fail(`decoded ${packets.length} packets, expected ${expected.length}`);
  let fields = 0;
  packets.forEach((packet, i) => {
    const want = expected[i];
    const h = packet.header;
    const where = `packet ${i} (${want.name})`;
    if (h.magic !== 0xFD) fail(`${where}: not MAVLink 2`);
    for (const key of ['msgid', 'sysid', 'compid', 'seq']) {
      if (h[key] !== want[key]) fail(`${where}: header ${key} ${h[key]} != ${want[key]}`);
    }
    const clazz = REGISTRY[h.msgid];
    if (!clazz) fail(`${where}: node-mavlink does not know msgid ${h.msgid}`);
    if (clazz.MSG_NAME !== want.name) fail(`${where}: node-mavlink calls it ${clazz.MSG_NAME}`);
    // Independent checksum: CRC-16/MCRF4XX over header+payload and node-mavlink's CRC_EXTRA.
    const crc = mavlink.x25crc(packet.buffer, 1, 2, clazz.MAGIC_NUMBER);
    if (crc !== packet.crc) fail(`${where}: checksum ${packet.crc} != ${crc}`);
    const data = packet.protocol.data(packet.payload, clazz);
    for (const field of clazz.FIELDS) {
      if (!(field.source in want.fields)) {
        // Extension fields racer does not define (none expected) would show up here.
        fail(`${where}: racer did not describe field ${field.source}`);
      }
      const value = data[field.name];
      const wantValue = want.fields[field.source];
      if (field.length > 0) {
        if (!Array.isArray(wantValue) || wantValue.length !== field.length)
          fail(`${where}: ${field.source} length`);
        wantValue.forEach((v, k) => {
          if (!sameValue(v, value[k], field.type))
            fail(`${where}: ${field.source}[${k}] = ${value[k]}, racer wrote ${v}`);
        });
      } else if (!sameValue(wantValue, value, field.type)) {
        fail(`${where}: ${field.source} = ${value}, racer wrote ${wantValue}`);
      }
      fields++;
    }
    for (const name of Object.keys(want.fields)) {
      if (!clazz.FIELDS.some((f) => f.source === name))
        fail(`${where}: node-mavlink has no field ${name}`);
    }
  });
  console.log(`interop: node-mavlink decoded ${packets.length} racer frames, ${fields} fields ` +
              'and every checksum match');
}

function encode(outPath, valuesPath) {
  const f = Math.fround;
  const heartbeat = new mavlink.minimal.Heartbeat();
  heartbeat.customMode = 0x00060000;  // PX4 main mode OFFBOARD
  heartbeat.type = 2;                 // MAV_TYPE_QUADROTOR
  heartbeat.autopilot = 12;           // MAV_AUTOPILOT_PX4
  heartbeat.baseMode = 129;           // armed | custom mode enabled
  heartbeat.systemStatus = 4;         // MAV_STATE_ACTIVE
  heartbeat.mavlinkVersion = 3;

  const odometry = new mavlink.common.Odometry();
  odometry.timeUsec = 1234567890123n;
  odometry.x = 1.25; odometry.y = -2.5; odometry.z = -3.75;
  // 30 deg yaw about NED down: (cos 15, 0, 0, sin 15)
  odometry.q = [Math.cos(Math.PI / 12), 0, 0, Math.sin(Math.PI / 12)];
  odometry.vx = 0.1; odometry.vy = -0.2; odometry.vz = 0.3;
  odometry.rollspeed = 0.01; odometry.pitchspeed = -0.02; odometry.yawspeed = 0.03;
  odometry.poseCovariance = Array.from({ length: 21 }, (_, k) => 0.001 * (k + 1));
  odometry.velocityCovariance = Array.from({ length: 21 }, (_, k) => -0.5 * k);
  odometry.frameId = 1;       // MAV_FRAME_LOCAL_NED
  odometry.childFrameId = 12; // MAV_FRAME_BODY_FRD
  odometry.resetCounter = 3;
  odometry.estimatorType = 4;
  odometry.quality = -1;

  const sysid = 1, compid = 1;
  const protocol = new mavlink.MavLinkProtocolV2(sysid, compid);
  const frames = [protocol.serialize(heartbeat, 17), protocol.serialize(odometry, 18)];
  fs.writeFileSync(outPath, Buffer.concat(frames));
  const values = {
    heartbeat: {
      seq: 17, sysid, compid, custom_mode: heartbeat.customMode, type: heartbeat.type,
      autopilot: heartbeat.autopilot, base_mode: heartbeat.baseMode,
      system_status: heartbeat.systemStatus, mavlink_version: heartbeat.mavlinkVersion,
    },
    odometry: {
      seq: 18, sysid, compid, time_usec: Number(odometry.timeUsec),
      x: f(odometry.x), y: f(odometry.y), z: f(odometry.z), q: odometry.q.map(f),
      vx: f(odometry.vx), vy: f(odometry.vy), vz: f(odometry.vz),
      rollspeed: f(odometry.rollspeed), pitchspeed: f(odometry.pitchspeed),
      yawspeed: f(odometry.yawspeed), pose_covariance: odometry.poseCovariance.map(f),
      velocity_covariance: odometry.velocityCovariance.map(f), frame_id: odometry.frameId,
      child_frame_id: odometry.childFrameId, reset_counter: odometry.resetCounter,
      estimator_type: odometry.estimatorType, quality: odometry.quality,
    },
  };
  fs.writeFileSync(valuesPath, JSON.stringify(values, null, 1));
  console.log(`interop: node-mavlink encoded HEARTBEAT and ODOMETRY to ${outPath}`);
}

const [mode, a, b] = process.argv.slice(2);
if (mode === 'decode' && a && b) {
  decode(a, b).catch((e) => fail(e.stack || String(e)));
} else if (mode === 'encode' && a && b) {
  encode(a, b);
} else {
  fail('usage: interop.cjs decode FRAMES.bin EXPECTED.json | encode OUT.bin VALUES.json');
}
