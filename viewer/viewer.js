// racer run viewer: the page script of view.html (three.js is inlined before it as the global
// THREE; the run is the JSON in <script id="run-data">). World frame: x forward, y left, z up,
// metres and seconds on the run's clock.
//
// URL hash options (used by the tests): t=<seconds> opens paused at that time; w=<px>&h=<px>
// fixes the canvas size; probes=<t1>,<t2>,... reports screen pixels at those times too.
// The element #status reports "ok" or the errors seen, and data-probes holds the screen pixels
// of the drone, the first gate's top and the first obstacle (for screenshot checks).
(function () {
  'use strict';
  const statusEl = document.getElementById('status');
  const errors = [];
  function report() {
    statusEl.dataset.errors = String(errors.length);
    statusEl.textContent = errors.length ? 'errors: ' + errors.join(' | ') : 'ok';
  }
  window.addEventListener('error', (e) => { errors.push(String(e.message)); report(); });
  const consoleError = console.error.bind(console);
  console.error = function (...args) { errors.push(args.map(String).join(' ')); report(); consoleError(...args); };

  const data = JSON.parse(document.getElementById('run-data').textContent);
  document.getElementById('title').textContent = data.title || 'racer run';

  // Colours (sRGB hex); the tests read some of them back from screenshots.
  const COLORS = {
    background: 0xf2f4f7, ground: 0xb8bec8, flownPast: 0x1a1a1a, flownFuture: 0xc4c8d0,
    drone: 0xe01010, gate: 0x1d4ed8, obstacle: 0xf07f1a, plan: 0xc026d3, detection: 0x16a34a,
  };

  // ---------------------------------------------------------------- time helpers
  /** Index i with times[i] <= t < times[i + 1] (clamped), by bisection. */
  function bracket(times, t) {
    let lo = 0, hi = times.length - 1;
    if (hi <= 0 || t <= times[0]) return 0;
    if (t >= times[hi]) return hi;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (times[mid] <= t) lo = mid; else hi = mid;
    }
    return lo;
  }
  /** Linear interpolation of points (arrays of 3) at times, clamped at the ends. */
  function at(times, points, t) {
    const i = bracket(times, t);
    const a = points[i];
    if (i + 1 >= points.length) return new THREE.Vector3(a[0], a[1], a[2]);
    const b = points[i + 1];
    const u = Math.min(1, Math.max(0, (t - times[i]) / (times[i + 1] - times[i] || 1)));
    return new THREE.Vector3(a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2]));
  }

  // ---------------------------------------------------------------- scene
  const canvas = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(COLORS.background);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.4);
  sun.position.set(-3, -5, 10);
  scene.add(sun);

  // Extent of everything shown.
  const box = new THREE.Box3();
  const grow = (p) => box.expandByPoint(new THREE.Vector3(p[0], p[1], p[2]));
  data.position.forEach(grow);
  data.gates.forEach((g) => g.center.p.forEach(grow));
  data.obstacles.forEach((o) => o.center.p.forEach(grow));
  if (box.isEmpty()) box.set(new THREE.Vector3(-5, -5, 0), new THREE.Vector3(5, 5, 2));
  box.expandByPoint(new THREE.Vector3(box.min.x, box.min.y, 0));
  const center = box.getCenter(new THREE.Vector3());
  const size = Math.max(box.getSize(new THREE.Vector3()).length(), 4);

  const grid = new THREE.GridHelper(Math.ceil(size * 1.5), Math.ceil(size * 1.5), COLORS.ground, COLORS.ground);
  grid.rotation.x = Math.PI / 2;  // GridHelper lies in x-z; the ground is x-y
  grid.position.set(Math.round(center.x), Math.round(center.y), 0);
  scene.add(grid);
  scene.add(new THREE.AxesHelper(1.0));

  // Flown path: whole path faint, the part flown so far dark.
  const flownPoints = data.position.map((p) => new THREE.Vector3(p[0], p[1], p[2]));
  const future = new THREE.Line(new THREE.BufferGeometry().setFromPoints(flownPoints),
    new THREE.LineBasicMaterial({ color: COLORS.flownFuture }));
  const past = new THREE.Line(new THREE.BufferGeometry().setFromPoints(flownPoints),
    new THREE.LineBasicMaterial({ color: COLORS.flownPast }));
  scene.add(future, past);
  const drone = new THREE.Mesh(new THREE.SphereGeometry(Math.max(0.15, 0.012 * size), 24, 16),
    new THREE.MeshBasicMaterial({ color: COLORS.drone }));
  scene.add(drone);

  // Gates: rings (torus about the normal) or rectangular frames, moving on their sampled paths.
  const zAxis = new THREE.Vector3(0, 0, 1);
  const gateMaterial = new THREE.MeshLambertMaterial({ color: COLORS.gate });
  const gates = data.gates.map((g) => {
    const group = new THREE.Group();
    const tube = Math.max(g.thickness / 2, 0.05);
    if (g.shape === 'rectangle') {
      const [w, h] = g.size;
      const bar = (sx, sy, sz, x, y, z) => {
        const m = new THREE.Mesh(new THREE.BoxGeometry(sx, sy, sz), gateMaterial);
        m.position.set(x, y, z);
        group.add(m);
      };
      // Local frame: z = normal, x horizontal, y up in the gate plane.
      bar(w + 4 * tube, 2 * tube, 2 * tube, 0, h / 2 + tube, 0);
      bar(w + 4 * tube, 2 * tube, 2 * tube, 0, -h / 2 - tube, 0);
      bar(2 * tube, h, 2 * tube, w / 2 + tube, 0, 0);
      bar(2 * tube, h, 2 * tube, -w / 2 - tube, 0, 0);
    } else {
      group.add(new THREE.Mesh(new THREE.TorusGeometry(g.radius, tube, 16, 64), gateMaterial));
    }
    const yaw = g.yaw_deg * Math.PI / 180;
    const normal = new THREE.Vector3(Math.cos(yaw), Math.sin(yaw), 0);
    // Local z -> normal, local y -> world up.
    const basis = new THREE.Matrix4().makeBasis(
      new THREE.Vector3().crossVectors(zAxis, normal).normalize(), zAxis.clone(), normal);
    group.quaternion.setFromRotationMatrix(basis);
    scene.add(group);
    return { data: g, object: group };
  });

  const obstacleMaterial = new THREE.MeshLambertMaterial({ color: COLORS.obstacle });
  const obstacles = data.obstacles.map((o) => {
    const mesh = new THREE.Mesh(new THREE.SphereGeometry(1, 32, 16), obstacleMaterial);
    mesh.scale.set(o.semi_axes[0], o.semi_axes[1], o.semi_axes[2]);
    scene.add(mesh);
    return { data: o, object: mesh };
  });

  // Plan in flight: the last replan at or before the current time.
  const planLine = new THREE.Line(new THREE.BufferGeometry(),
    new THREE.LineBasicMaterial({ color: COLORS.plan }));
  scene.add(planLine);
  let shownPlan = -2;
  const planTimes = data.plans.map((p) => p.t);

  // Detections of the last DETECTION_WINDOW seconds.
  const DETECTION_WINDOW = 0.5;  // s
  const detectionTimes = data.detections.map((d) => d.t);
  const detectionMaterial = new THREE.MeshBasicMaterial({ color: COLORS.detection });
  const detectionGeometry = new THREE.SphereGeometry(Math.max(0.12, 0.008 * size), 12, 8);
  const detectionPool = [];

  // ---------------------------------------------------------------- camera and mouse orbit
  const camera = new THREE.PerspectiveCamera(45, 1, 0.05, size * 20);
  camera.up.set(0, 0, 1);
  const orbit = { azimuth: -2.2, elevation: 0.75, distance: 1.25 * size, target: center.clone() };
  function placeCamera() {
    const ce = Math.cos(orbit.elevation);
    camera.position.set(
      orbit.target.x + orbit.distance * ce * Math.cos(orbit.azimuth),
      orbit.target.y + orbit.distance * ce * Math.sin(orbit.azimuth),
      orbit.target.z + orbit.distance * Math.sin(orbit.elevation));
    camera.lookAt(orbit.target);
  }
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    orbit.azimuth -= 0.006 * (e.clientX - drag.x);
    orbit.elevation = Math.min(1.5, Math.max(0.05, orbit.elevation + 0.006 * (e.clientY - drag.y)));
    drag = { x: e.clientX, y: e.clientY };
    render();
  });
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    orbit.distance = Math.min(size * 8, Math.max(1, orbit.distance * Math.exp(0.001 * e.deltaY)));
    render();
  }, { passive: false });

  // ---------------------------------------------------------------- time and controls
  const slider = document.getElementById('time');
  const label = document.getElementById('clock');
  const playButton = document.getElementById('play');
  const t0 = data.time.length ? data.time[0] : 0;
  const t1 = data.time.length ? data.time[data.time.length - 1] : 0;
  slider.min = String(t0);
  slider.max = String(t1);
  slider.step = '0.01';
  let now = t0;
  let playing = true;
  let last = null;

  function setTime(t) {
    now = Math.min(t1, Math.max(t0, t));
    slider.value = String(now);
    const i = bracket(data.time, now);
    label.textContent = now.toFixed(2) + ' s  ' +
      (data.speed.length ? data.speed[i].toFixed(1) + ' m/s' : '');
    past.geometry.setDrawRange(0, i + 1);
    if (data.position.length) drone.position.copy(at(data.time, data.position, now));
    gates.forEach((g) => g.object.position.copy(at(g.data.center.t, g.data.center.p, now)));
    obstacles.forEach((o) => o.object.position.copy(at(o.data.center.t, o.data.center.p, now)));
    const plan = planTimes.length && now >= planTimes[0] ? bracket(planTimes, now) : -1;
    if (plan !== shownPlan) {
      shownPlan = plan;
      const pts = plan >= 0 ? data.plans[plan].points.map((p) => new THREE.Vector3(p[0], p[1], p[2])) : [];
      planLine.geometry.dispose();
      planLine.geometry = new THREE.BufferGeometry().setFromPoints(pts);
    }
    let shown = 0;
    for (let k = 0; k < data.detections.length; ++k) {
      if (detectionTimes[k] > now || detectionTimes[k] < now - DETECTION_WINDOW) continue;
      if (shown === detectionPool.length) {
        const m = new THREE.Mesh(detectionGeometry, detectionMaterial);
        scene.add(m);
        detectionPool.push(m);
      }
      const c = data.detections[k].center;
      detectionPool[shown].position.set(c[0], c[1], c[2]);
      detectionPool[shown].visible = true;
      ++shown;
    }
    for (let k = shown; k < detectionPool.length; ++k) detectionPool[k].visible = false;
    render();
  }

  function pixelOf(v) {
    const p = v.clone().project(camera);
    const w = canvas.clientWidth, h = canvas.clientHeight;
    return [Math.round((p.x + 1) / 2 * w), Math.round((1 - p.y) / 2 * h)];
  }

  function render() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) ||
        canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
      renderer.setSize(w, h, false);
      camera.aspect = w / Math.max(h, 1);
      camera.updateProjectionMatrix();
    }
    placeCamera();
    camera.updateMatrixWorld();
    renderer.render(scene, camera);
    statusEl.dataset.frames = String(Number(statusEl.dataset.frames || 0) + 1);
  }

  /** Screen pixels of the drone, the first gate's top and the first obstacle now. */
  function probe() {
    const probes = { time: now, drone: pixelOf(drone.position) };
    if (gates.length) {
      const g = gates[0];
      const top = g.data.shape === 'rectangle' ? g.data.size[1] / 2 + Math.max(g.data.thickness / 2, 0.05) : g.data.radius;
      probes.gate_top = pixelOf(g.object.position.clone().add(new THREE.Vector3(0, 0, top)));
    }
    if (obstacles.length) probes.obstacle = pixelOf(obstacles[0].object.position);
    return probes;
  }

  function tick(stamp) {
    if (playing && last !== null) {
      let t = now + (stamp - last) / 1000;
      if (t > t1) t = t0;  // loop
      setTime(t);
    }
    last = stamp;
    requestAnimationFrame(tick);
  }

  slider.addEventListener('input', () => { setTime(Number(slider.value)); });
  playButton.addEventListener('click', () => {
    playing = !playing;
    playButton.textContent = playing ? 'pause' : 'play';
  });
  window.addEventListener('resize', render);

  const hash = new URLSearchParams(window.location.hash.slice(1));
  if (hash.has('w') && hash.has('h')) {
    canvas.style.width = Number(hash.get('w')) + 'px';
    canvas.style.height = Number(hash.get('h')) + 'px';
  }
  if (hash.has('t')) playing = false;
  playButton.textContent = playing ? 'pause' : 'play';
  const start = hash.has('t') ? Number(hash.get('t')) : t0;
  const probes = [];
  if (hash.has('probes')) {
    for (const t of hash.get('probes').split(',').map(Number)) {
      setTime(t);
      probes.push(probe());
    }
  }
  setTime(start);
  probes.push(probe());
  statusEl.dataset.probes = JSON.stringify(probes);
  report();
  requestAnimationFrame(tick);
  window.racerViewer = { setTime, render, data };
})();
