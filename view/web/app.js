// srf view's page (docs/VIEWER.md): loads the scene, builds the controls, keeps the state that
// the server renders, streams frames over the WebSocket, draws them on #view and keeps the light
// handles over them. Plain script, no build step; index.html loads it with the page's token.
'use strict';
(() => {
  const token = new URLSearchParams(location.search).get('token') || '';
  const SVG_NS = 'http://www.w3.org/2000/svg';
  const DISPLAY_SIDE_PX = 512;  // the picture's longer side on the page
  const FULL_DELAY_MS = 150;    // a full frame this long after the last input event
  const ORBIT_RAD_PER_PX = 0.01;
  const MAX_ELEVATION = 89 * Math.PI / 180;
  const MAX_COORDINATE_M = 100;  // the server's bound on every position

  const $ = (id) => document.getElementById(id);
  const withToken = (path) =>
    path + (path.includes('?') ? '&' : '?') + 'token=' + encodeURIComponent(token);
  const copy = (value) => (value === undefined ? undefined : JSON.parse(JSON.stringify(value)));
  const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));

  // ---- 3-vectors, as arrays -------------------------------------------------------------------
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) =>
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const normalize = (a) => scale(a, 1 / Math.hypot(a[0], a[1], a[2]));
  const clampPosition = (p) => p.map((x) => clamp(x, -MAX_COORDINATE_M, MAX_COORDINATE_M));

  // ---- what the page keeps ----------------------------------------------------------------------
  let scene = null;   // /api/scene
  let state = null;   // the state every request sends; starts as scene.state
  let socket = null;
  let seq = 0;                    // the last request's seq
  const inputTimes = new Map();   // seq of a draft sent for an input event -> performance.now()
  let fullTimer = 0;
  let selected = 0;               // the selected light's index
  let drag = null;                // the pointer drag in progress: an orbit or a light
  let play = null;                // playback in progress
  let drawQueue = Promise.resolve();  // frames are decoded and drawn in the order they came
  let lastHeader = null;          // the last drawn frame's header
  let lastError = '';             // the server's last error message
  let notice = '';                // what the page itself last said (loading, saving)

  // For tests (docs/VIEWER.md, "The page").
  const waiting = new Map();  // seq -> {resolve, sentMs} of srfView.request
  const view = window.srfView = {
    frames: [], latencies: [], lastFrame: null, errors: [], ready: false,
    state: () => copy(state),
    // Changes the state by `patch`, sends one request of `quality` through the page's socket and
    // resolves with the frame's record and the milliseconds from sending to drawn.
    request: (quality, patch = {}) => new Promise((resolve) => {
      Object.assign(state, copy(patch));
      const s = send(quality);
      if (s === null) return resolve(null);
      waiting.set(s, {resolve, sentMs: performance.now()});
    }),
  };

  // ---- #status ----------------------------------------------------------------------------------
  function showStatus() {
    const lines = [];
    if (lastHeader) {
      const h = lastHeader;
      lines.push(`frame ${h.seq}: ${h.quality} ${h.width}×${h.height}, ` +
                 `rendered in ${(h.render_s * 1000).toFixed(0)} ms`);
    }
    if (state) {
      const k = (n) => (n ? String(n) : 'preset');
      const lights = state.lights == null ? 'animation' : String(state.lights.length);
      lines.push(`t ${(state.time_s ?? 0).toFixed(2)} s · ${state.preset} · ${state.mode} · ` +
                 `k views ${k(state.k_views)}, lamps ${k(state.k_lamps)} · ` +
                 `exposure ${(state.exposure ?? 0).toFixed(1)} · ` +
                 `environment ${state.environment?.name ?? 'none'} · ` +
                 `camera ${state.camera == null ? 'animation' : 'orbit'} · lights ${lights}`);
    }
    if (lastError) lines.push('error: ' + lastError);
    if (notice) lines.push(notice);
    $('status').textContent = lines.join('\n');
  }
  function say(text) {
    notice = text;
    showStatus();
  }

  // ---- the scene and the controls ---------------------------------------------------------------
  async function start() {
    if (!token) return say('the page URL has no token: open the URL that srf view printed');
    let response;
    try {
      response = await fetch(withToken('api/scene'));
    } catch (error) {
      return say('cannot reach the server: ' + error.message);
    }
    if (!response.ok) {
      const why = response.status === 403 ? 'the token is missing or wrong'
                                          : (await response.text()).trim().split('\n')[0];
      return say(`cannot load the scene (HTTP ${response.status}): ${why}`);
    }
    scene = await response.json();
    state = copy(scene.state);
    buildControls();
    syncControls();
    layoutStage();
    drawHandles();
    say('connecting…');
    connect();
  }

  function fillSelect(id, names) {
    $(id).replaceChildren(...names.map((name) => new Option(name, name)));
  }

  // Calls change(element) on each input event of the control, then renders (unless change
  // returns false: an unfinished value).
  function onInput(id, change, event = 'input') {
    const element = $(id);
    element.addEventListener(event, () => {
      if (change(element) !== false) stateChanged();
    });
  }

  function buildControls() {
    $('scan-name').textContent = scene.scan + (scene.animation ? ' · ' + scene.animation : '');
    fillSelect('environment', scene.environments);
    fillSelect('preset', scene.presets);
    fillSelect('mode', scene.modes);
    const time = $('time');
    time.max = scene.duration_s;
    time.step = 1 / scene.fps;
    $('play').disabled = !(scene.duration_s > 0);

    const warps = $('warps');
    warps.hidden = scene.warps.length === 0;
    scene.warps.forEach((warp, i) => {
      const output = document.createElement('output');
      output.id = `warp-${i}-value`;
      const range = Object.assign(document.createElement('input'),
                                  {type: 'range', id: `warp-${i}`, min: -2, max: 2, step: 0.01});
      const label = document.createElement('label');
      label.append(`warp ${i} (${warp.type}) `, output, range);
      warps.appendChild(label);
    });

    onInput('time', (input) => {
      state.time_s = clamp(Number(input.value), 0, scene.duration_s);
      if (play) startPlay();  // playback goes on from the scrubbed time
    });
    onInput('environment', (select) => {
      state.environment = {name: 'none', rotation_deg: 0, intensity: 1, ...state.environment,
                           name: select.value};
    });
    onInput('preset', (select) => { state.preset = select.value; });
    onInput('mode', (select) => { state.mode = select.value; });
    for (const [id, key] of [['k-views', 'k_views'], ['k-lamps', 'k_lamps']]) {
      $(id).max = scene.limits.max_k;
      onInput(id, (input) => {
        if (input.value === '' || !Number.isFinite(Number(input.value))) return false;
        state[key] = clamp(Math.round(Number(input.value)), 0, scene.limits.max_k);
        input.value = state[key];
      });
    }
    onInput('exposure', (input) => { state.exposure = Number(input.value); });
    scene.warps.forEach((warp, i) => onInput(`warp-${i}`, (input) => {
      state.warp_amounts = state.warp_amounts ?? scene.warps.map(() => 1);
      state.warp_amounts[i] = Number(input.value);
    }));

    onInput('add-light', addLight, 'click');
    onInput('remove-light', removeLight, 'click');
    onInput('light-color', (input) => {
      ensureLights();
      const light = state.lights[selected];
      if (!light) return false;
      light.color = colorFromHex(input.value, light.color);
    });

    $('play').addEventListener('click', () => (play ? stopPlay() : startPlay()));
    $('reset').addEventListener('click', reset);
    $('save-png').addEventListener('click', (e) =>
      download('api/still?format=png', 'still.png', e.currentTarget));
    $('save-exr').addEventListener('click', (e) =>
      download('api/still?format=exr', 'still.exr', e.currentTarget));
    $('save-key').addEventListener('click', (e) =>
      download('api/key', 'key.yaml', e.currentTarget));
    listenToStage();
  }

  // The controls show the state (at the start and after #reset).
  function syncControls() {
    $('time').value = state.time_s ?? 0;
    $('environment').value = state.environment?.name ?? 'none';
    $('preset').value = state.preset;
    $('mode').value = state.mode;
    $('k-views').value = state.k_views ?? 0;
    $('k-lamps').value = state.k_lamps ?? 0;
    $('exposure').value = state.exposure ?? scene.exposure;
    scene.warps.forEach((warp, i) => { $(`warp-${i}`).value = state.warp_amounts?.[i] ?? 1; });
    syncLabels();
  }

  // The numbers printed beside the range inputs.
  function syncLabels() {
    $('time-value').textContent = `${(state.time_s ?? 0).toFixed(2)} s`;
    $('exposure-value').textContent = Number($('exposure').value).toFixed(1);
    scene.warps.forEach((warp, i) => {
      $(`warp-${i}-value`).textContent = Number($(`warp-${i}`).value).toFixed(2);
    });
  }

  // After any change of the state by the user: the page follows, and the server renders it.
  function stateChanged() {
    syncLabels();
    drawHandles();
    showStatus();
    renderInput();
  }

  function reset() {
    stopPlay(false);
    clearTimeout(fullTimer);
    state = copy(scene.state);
    selected = 0;
    syncControls();
    drawHandles();
    send('full');
  }

  // ---- requests over the socket -----------------------------------------------------------------
  const connected = () => socket?.readyState === WebSocket.OPEN;

  function connect() {
    const url = new URL(withToken('ws'), location.href);
    url.protocol = url.protocol === 'https:' ? 'wss:' : 'ws:';
    socket = new WebSocket(url);
    socket.binaryType = 'arraybuffer';
    socket.onopen = () => {
      send('full');  // the first request: scene.state as it came
      $('app').disabled = false;
      say('');
    };
    socket.onmessage = (event) =>
      (typeof event.data === 'string' ? onText(event.data) : onFrame(event.data));
    socket.onclose = (event) => {
      $('app').disabled = true;
      stopPlay(false);
      say(`the frame socket closed (code ${event.code}): the server has stopped or has 8 ` +
          'viewers already; reload the page, or open the new URL if srf view was restarted');
    };
  }

  // Sends the state to render; returns the request's seq (null when the socket is not open).
  function send(quality) {
    if (!connected()) return null;
    seq += 1;
    socket.send(JSON.stringify({type: 'render', seq, quality, state}));
    return seq;
  }

  // An input event: a draft now (its latency counted when it is answered), and a full frame
  // FULL_DELAY_MS after the last one. The server keeps only the newest request, so nothing waits.
  function renderInput() {
    const s = send('draft');
    if (s !== null) inputTimes.set(s, performance.now());
    clearTimeout(fullTimer);
    fullTimer = setTimeout(() => send('full'), FULL_DELAY_MS);
  }

  function onText(text) {
    const message = JSON.parse(text);
    if (message.type !== 'error') return;
    view.errors.push(message.message);
    lastError = (message.seq == null ? '' : `request ${message.seq}: `) + message.message;
    if (play && message.seq === play.waiting) play.waiting = null;
    showStatus();
  }

  // A frame: uint32 LE n | n bytes of JSON header | the image file.
  function onFrame(buffer) {
    const n = new DataView(buffer).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
    const image = new Uint8Array(buffer, 4 + n);
    drawQueue = drawQueue.then(() => drawFrame(header, image))
                         .catch((error) => say('cannot draw a frame: ' + error.message));
  }

  async function drawFrame(header, image) {
    const type = header.format === 'png' ? 'image/png' : 'image/jpeg';
    const bitmap = await createImageBitmap(new Blob([image], {type}));
    const canvas = $('view');
    if (canvas.width !== header.width || canvas.height !== header.height) {
      canvas.width = header.width;
      canvas.height = header.height;
    }
    canvas.getContext('2d').drawImage(bitmap, 0, 0, canvas.width, canvas.height);
    bitmap.close();
    const drawnMs = performance.now();

    // This frame answers its own input event; drafts before it were dropped by the server.
    const inputMs = inputTimes.get(header.seq);
    if (inputMs !== undefined) view.latencies.push(drawnMs - inputMs);
    for (const s of inputTimes.keys()) if (s <= header.seq) inputTimes.delete(s);

    view.lastFrame = {seq: header.seq, quality: header.quality, format: header.format,
                      bytes: base64(image)};
    view.frames.push({seq: header.seq, quality: header.quality, width: header.width,
                      height: header.height, render_s: header.render_s, drawn_ms: drawnMs});
    view.ready = true;
    const w = waiting.get(header.seq);
    if (w) {
      waiting.delete(header.seq);
      w.resolve({...view.frames[view.frames.length - 1], ms: drawnMs - w.sentMs});
    }
    if (play && play.waiting !== null && header.seq >= play.waiting) play.waiting = null;
    lastHeader = header;
    showStatus();
  }

  function base64(bytes) {
    let text = '';
    for (let i = 0; i < bytes.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    }
    return btoa(text);
  }

  // ---- playback ---------------------------------------------------------------------------------
  // Steps through the animation's frames in real time, one draft request in flight at a time.
  function startPlay() {
    if (play) cancelAnimationFrame(play.raf);
    play = {startMs: performance.now(), startFrame: Math.round((state.time_s ?? 0) * scene.fps),
            waiting: play?.waiting ?? null, sentTime: null, raf: 0};
    $('play').textContent = 'Pause';
    play.raf = requestAnimationFrame(tick);
  }

  function tick(now) {
    const frame = (play.startFrame + Math.floor((now - play.startMs) * scene.fps / 1000)) %
                  scene.frames;
    const time = Math.min(scene.duration_s, frame / scene.fps);
    if (time !== state.time_s) {
      state.time_s = time;
      $('time').value = time;
      syncLabels();
    }
    if (play.waiting === null && time !== play.sentTime) {
      play.waiting = send('draft');
      play.sentTime = time;
    }
    play.raf = requestAnimationFrame(tick);
  }

  // Pausing renders the time reached at full quality (unless render is false).
  function stopPlay(render = true) {
    if (!play) return;
    cancelAnimationFrame(play.raf);
    play = null;
    $('play').textContent = 'Play';
    if (render) {
      showStatus();
      send('full');
    }
  }

  // ---- the camera: a pinhole as the server's, and the orbit about the scene's centre ------------
  const frameSize = () => [state.width || scene.width, state.height || scene.height];
  const viewCamera = () => state.camera ?? scene.camera;  // null: the animation's (at time 0)

  // Forward f, right r, down d (image y down), and the intrinsics of the frame's pixels.
  function pinhole(camera) {
    const [width, height] = frameSize();
    const f = normalize(sub(camera.look_at_m, camera.eye_m));
    const r = normalize(cross(f, camera.up));
    return {eye: camera.eye_m, f, r, d: cross(f, r), cx: width / 2, cy: height / 2,
            fx: width / 2 / Math.tan(camera.fov_deg * Math.PI / 360)};
  }

  // A point to frame pixels (u, v) and its depth z along f (the inverse of pointAt, so a point
  // behind the camera lands where it would in front of it).
  function project(cam, p) {
    const q = sub(p, cam.eye);
    const z = dot(q, cam.f);
    const s = cam.fx / Math.max(Math.abs(z), 1e-9);
    return {u: s * dot(q, cam.r) + cam.cx, v: s * dot(q, cam.d) + cam.cy, z};
  }

  // The point at depth z along f under frame pixel (u, v). For a point behind the camera (z < 0)
  // the picture's offsets are taken at |z|, so that it moves the way the pointer does.
  const pointAt = (cam, u, v, z) =>
    add(add(cam.eye, scale(cam.f, z)),
        scale(add(scale(cam.r, u - cam.cx), scale(cam.d, v - cam.cy)), Math.abs(z) / cam.fx));

  // The camera's eye about the scene's centre: azimuth, elevation (radians) and distance.
  function orbitOf(camera) {
    const v = sub(camera.eye_m, scene.centre_m);
    const dist = Math.hypot(v[0], v[1], v[2]);
    return {az: Math.atan2(v[1], v[0]), el: Math.asin(clamp(v[2] / dist, -1, 1)), dist};
  }

  // Makes the state's camera the orbit camera at (az, el, dist), looking at the centre, z up.
  function setOrbit({az, el, dist}) {
    const c = scene.centre_m;
    const r = scene.radius_m;
    const far = MAX_COORDINATE_M - Math.max(...c.map(Math.abs));  // keeps the eye in bounds
    const minDist = Math.max(0.2 * r, 0.002);
    dist = clamp(dist, minDist, Math.max(minDist, Math.min(50 * r, far)));
    el = clamp(el, -MAX_ELEVATION, MAX_ELEVATION);
    state.camera = {
      eye_m: [c[0] + dist * Math.cos(el) * Math.cos(az), c[1] + dist * Math.cos(el) * Math.sin(az),
              c[2] + dist * Math.sin(el)],
      look_at_m: [...c], up: [0, 0, 1], fov_deg: viewCamera().fov_deg,
    };
  }

  // ---- the picture: its size on the page, the handles, the pointer ------------------------------
  function layoutStage() {
    const [width, height] = frameSize();
    const s = DISPLAY_SIDE_PX / Math.max(width, height);
    $('stage').style.width = `${width * s}px`;
    $('stage').style.height = `${height * s}px`;
  }

  // A pointer event's position in frame pixels (the SVG's viewBox units).
  function framePoint(event) {
    const box = $('stage').getBoundingClientRect();
    const [width, height] = frameSize();
    return [(event.clientX - box.left) * width / box.width,
            (event.clientY - box.top) * height / box.height];
  }

  const shownLights = () => state.lights ?? scene.lights;  // null: the animation's (at time 0)
  function ensureLights() {
    if (state.lights == null) state.lights = copy(scene.lights);
  }

  // One circle.light-handle per light at its projection, in the light's colour. A light behind
  // the camera (a capture lamp often is) or outside the picture is pinned to the picture's edge
  // (class "outside") and still drags. Also keeps the light buttons and #light-color in step.
  function drawHandles() {
    const svg = $('handles');
    const [width, height] = frameSize();
    svg.setAttribute('viewBox', `0 0 ${width} ${height}`);
    const unit = width / $('stage').getBoundingClientRect().width;  // frame pixels per CSS px
    const cam = pinhole(viewCamera());
    const lights = shownLights();
    selected = clamp(selected, 0, Math.max(0, lights.length - 1));
    while (svg.children.length > lights.length) svg.lastChild.remove();
    while (svg.children.length < lights.length) {
      const circle = document.createElementNS(SVG_NS, 'circle');
      circle.setAttribute('class', 'light-handle');
      svg.appendChild(circle);
    }
    lights.forEach((light, i) => {
      const circle = svg.children[i];
      const {u, v, z} = project(cam, light.position_m);
      const inset = 9 * unit;
      const pu = clamp(u, inset, width - inset), pv = clamp(v, inset, height - inset);
      circle.dataset.index = i;
      circle.setAttribute('cx', pu);
      circle.setAttribute('cy', pv);
      circle.classList.toggle('outside', z <= 0 || pu !== u || pv !== v);
      circle.setAttribute('r', 7 * unit);
      circle.setAttribute('fill', colorToHex(light.color));
      circle.setAttribute('stroke-width', (i === selected ? 3 : 1.5) * unit);
      circle.classList.toggle('selected', i === selected);
    });
    $('add-light').disabled = lights.length >= scene.limits.max_lights;
    $('remove-light').disabled = lights.length === 0;
    $('light-color').disabled = lights.length === 0;
    if (lights.length) $('light-color').value = colorToHex(lights[selected].color);
  }

  function listenToStage() {
    const stage = $('stage');
    stage.addEventListener('pointerdown', (event) => {
      if (event.button !== 0 || !connected()) return;
      event.preventDefault();
      stage.setPointerCapture(event.pointerId);
      const handle = event.target.closest('circle.light-handle');
      if (!handle) {
        drag = {orbit: orbitOf(viewCamera()), x: event.clientX, y: event.clientY};
        return;
      }
      // A light moves in the plane through it facing the camera: at its depth z along f, under
      // the pointer, keeping the offset between the pointer's ray and the light at the grab.
      selected = Number(handle.dataset.index);
      const cam = pinhole(viewCamera());
      const start = shownLights()[selected].position_m;
      const z = project(cam, start).z;
      const [u, v] = framePoint(event);
      drag = {light: selected, cam, z, offset: sub(start, pointAt(cam, u, v, z))};
      drawHandles();
    });
    stage.addEventListener('pointermove', (event) => {
      if (!drag) return;
      if (drag.orbit) {
        setOrbit({az: drag.orbit.az - (event.clientX - drag.x) * ORBIT_RAD_PER_PX,
                  el: drag.orbit.el + (event.clientY - drag.y) * ORBIT_RAD_PER_PX,
                  dist: drag.orbit.dist});
      } else {
        ensureLights();
        const [u, v] = framePoint(event);
        const {cam, z, offset} = drag;
        state.lights[drag.light].position_m = clampPosition(add(pointAt(cam, u, v, z), offset));
      }
      stateChanged();
    });
    const endDrag = () => { drag = null; };
    stage.addEventListener('pointerup', endDrag);
    stage.addEventListener('pointercancel', endDrag);
    stage.addEventListener('wheel', (event) => {
      event.preventDefault();
      if (!connected()) return;
      const orbit = orbitOf(viewCamera());
      const pixels = event.deltaMode === WheelEvent.DOM_DELTA_LINE ? event.deltaY * 16
                                                                  : event.deltaY;
      orbit.dist *= Math.exp(pixels * 0.001);
      setOrbit(orbit);
      stateChanged();
    }, {passive: false});
  }

  // ---- lights -----------------------------------------------------------------------------------
  // A white light between the camera and the object, up and right of the centre inside the
  // picture, as bright there as the first light is where it stands (intensity ∝ distance²).
  function addLight() {
    ensureLights();
    if (state.lights.length >= scene.limits.max_lights) return false;
    const cam = pinhole(viewCamera());
    const centre = scene.centre_m;
    const depth = dot(sub(centre, cam.eye), cam.f);
    const toward = Math.min(2 * scene.radius_m, depth / 2);
    const halfWidth = (depth - toward) * cam.cx / cam.fx;  // of the picture at the light's depth
    const position = add(centre, add(scale(cam.f, -toward), scale(sub(cam.r, cam.d), 0.4 * halfWidth)));
    const first = scene.lights[0];
    const dist = (p) => Math.hypot(...sub(p, centre));
    const intensity = first ? first.intensity * (dist(position) / dist(first.position_m)) ** 2 : 1;
    state.lights.push({position_m: clampPosition(position), color: [1, 1, 1],
                       intensity: clamp(intensity, 0, 1000)});
    selected = state.lights.length - 1;
  }

  function removeLight() {
    ensureLights();
    if (!state.lights.length) return false;
    state.lights.splice(selected, 1);
  }

  // A light's colour (linear, up to 100) as #rrggbb: scaled down by its largest component when
  // that is over 1, and picking a colour keeps that scale, so recolouring keeps the brightness.
  const colorScale = (color) => Math.max(1, ...color);
  function colorToHex(color) {
    const s = colorScale(color);
    return '#' + color.map((x) => Math.round(clamp(x / s, 0, 1) * 255)
                                      .toString(16).padStart(2, '0')).join('');
  }
  function colorFromHex(hex, old) {
    const s = colorScale(old);
    return [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16) / 255 * s);
  }

  // ---- downloads --------------------------------------------------------------------------------
  // POSTs the state and saves the answer as a file.
  async function download(path, filename, button) {
    button.disabled = true;
    say(`rendering ${filename}…`);
    try {
      const response = await fetch(withToken(path), {
        method: 'POST', headers: {'Content-Type': 'application/json'},
        body: JSON.stringify(state),
      });
      if (!response.ok) {
        const message = (await response.text()).trim();
        view.errors.push(message);
        throw new Error(`HTTP ${response.status}: ${message}`);
      }
      const url = URL.createObjectURL(await response.blob());
      const link = document.createElement('a');
      link.href = url;
      link.download = filename;
      link.click();
      setTimeout(() => URL.revokeObjectURL(url), 60000);  // after the download has started
      say(`saved ${filename}`);
    } catch (error) {
      say(`cannot save ${filename}: ${error.message}`);
    } finally {
      button.disabled = false;
    }
  }

  start();
})();
