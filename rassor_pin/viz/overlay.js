// The overlay of an exported run (rassor_pin.viz.html): t, each payload link's m^ and true
// mass, the paper's a2^ of the frame shown, and #t=SECONDS seeking. __DATA__ is replaced by
// the run's JSON (fps, speed, t, links [{name, m, m_true}], a2, estimator, commands, ...).
(function () {
  var D = __DATA__;
  var box = document.getElementById("rassor-overlay");
  function fmt(v, d) { return (v === null || !isFinite(v)) ? "  n/a" : v.toFixed(d); }
  function simTime() {
    var a = viewer.animator;
    return a ? a.time * D.speed : 0;
  }
  var width = 0;
  D.links.forEach(function (l) { width = Math.max(width, l.name.length); });
  function pad(s) { while (s.length < width) { s += " "; } return s; }
  function draw() {
    var t = simTime();
    var k = Math.max(0, Math.min(D.t.length - 1, Math.round((t - D.t[0]) * D.fps)));
    var lines = [D.robot + "  (" + D.speed + "x real time)", "t = " + fmt(D.t[k], 2) + " s"];
    D.links.forEach(function (l) {
      lines.push("m^ " + pad(l.name) + " = " + fmt(l.m[k], 3) + " kg  (true " +
        fmt(l.m_true[k], 3) + " kg)");
    });
    if (D.a2 !== null) { lines.push("a2^ = " + fmt(D.a2[k], 4) + " m"); }
    lines.push("estimate: " + D.estimator);
    if (D.links.length > 0) {
      lines.push("\u25cf magenta sphere: m^ (volume), yellow ring: true mass");
    }
    if (D.paper) { lines.push("\u25cf yellow / magenta dot: true / estimated CoM"); }
    lines.push("\u25a0 green ghost: desired pose q_d");
    box.textContent = lines.join("\n");
    requestAnimationFrame(draw);
  }
  function requested() {
    var s = (location.hash || "").replace(/^#/, "") + "&" +
      (location.search || "").replace(/^\?/, "");
    var m = /(?:^|&)t=([0-9.eE+-]+)/.exec(s);
    return m ? parseFloat(m[1]) : null;
  }
  // The page's drawing commands resolve asynchronously, the animation first (meshcat emits
  // the scene root first), and the animation may run meanwhile. Once every command has
  // been handled, restart the animation from frame 0 (or seek): three.js's mixer writes a
  // property only when its value changes between two updates, so each seek goes through
  // frame 0 (which the scene's own commands also show) to put every property in place.
  var pending = D.commands;
  var ready = false;
  var queued = null;
  function seek(t) {
    if (!ready) { queued = t; return; }
    var a = viewer.animator;
    var tau = Math.max(0, (t - D.t[0]) / D.speed);
    a.pause();
    a.reset();
    a.seek(tau);
    a.display_progress(tau);
  }
  function loaded() {
    if (ready) return;
    ready = true;
    if (queued !== null) {
      seek(queued);
    } else if (viewer.animator.actions.length > 0) {
      viewer.animator.reset();
      viewer.animator.play();
    }
  }
  var handle = viewer.handle_command_bytearray.bind(viewer);
  viewer.handle_command_bytearray = function (bytes) {
    try { return handle(bytes); } finally { if (--pending <= 0) loaded(); }
  };
  setTimeout(loaded, 5000);  // never wait for ever
  var t0 = requested();
  if (t0 !== null) { seek(t0); }
  window.addEventListener("hashchange", function () {
    var t = requested();
    if (t !== null) seek(t);
  });
  window.rassorSeek = seek;
  draw();
})();
