/* mailbot's web page: the delivery form, the queue, the robot panel and the STOP button.
 *
 * Served as-is (no build step, no framework, nothing from another origin) under the daemon's
 * Content-Security-Policy: `script-src 'self'` and `style-src 'self'`, so nothing here evaluates
 * strings as code or writes inline styles; the look is app.css's, switched by classes and
 * data- attributes.
 *
 * Everything a person typed or the robot read (recipient, sender, note, reasons, names, plate
 * text) reaches the page through `textContent` only, never as HTML.
 *
 * The data (the API of navigation/api/app.py; every request carries the session cookie, the
 * page never sees a token):
 *   GET  /api/me, /api/directory, /api/deliveries, /api/robot   at load
 *   GET  /api/events       Server-Sent Events: `job`, `robot` (2 Hz), `transition`, `read`
 *   POST /api/deliveries, /api/deliveries/{id}/cancel, /api/robot/{stop,resume,homed}
 *   GET  /api/map.svg every 1 s, /api/camera.jpg every 0.5 s (a new query string each time)
 *
 * The strings, Spanish and English, are the two tables below, chosen by <html lang> (which the
 * server sets from Accept-Language); a key missing in one falls back to English.
 */
(function () {
  "use strict";

  const STRINGS = {
    en: {
      subtitle: "Office mail robot",
      estop: "STOP",
      estop_title: "Emergency stop: stop the robot now",
      estop_banner: "Emergency stop latched",
      estop_banner_hint: "The robot stays still until an operator resumes it.",
      estop_sent: "STOP sent: the robot is stopping.",
      estop_failed: "STOP did not reach the robot ({error}). Press it again, or use the robot's own button.",
      session_lost: "Your session is not valid (any more): open the login link again.",
      live: "live",
      offline: "reconnecting…",
      me: "{name} ({role})",
      role_operator: "operator",
      role_staff: "staff",
      request_title: "Request a delivery",
      recipient: "Recipient",
      recipient_placeholder: "Type a name, e.g. nunez",
      sender: "From",
      note: "Note",
      submit: "Request delivery",
      sending: "Sending…",
      need_recipient: "Give the recipient's name.",
      requested: "Delivery #{id} for {name} queued.",
      not_found: "“{name}” is not in the directory.",
      did_you_mean: "Did you mean:",
      request_failed: "The delivery was not requested: {error}",
      queue_title: "Queue",
      queue_empty: "No deliveries yet.",
      col_id: "#",
      col_recipient: "Recipient",
      col_sender: "From",
      col_note: "Note",
      col_state: "State",
      col_attempts: "Trips",
      col_reason: "Reason",
      col_created: "Requested",
      col_actions: "Actions",
      door: "door {door}",
      cancel: "Cancel",
      cancelled: "Delivery #{id} cancelled.",
      cancel_failed: "Delivery #{id} was not cancelled: {error}",
      robot_title: "Robot",
      robot_state: "State",
      robot_status: "Status",
      robot_mission: "Mission",
      robot_trip: "On the tray",
      robot_pose: "Position",
      robot_battery: "Battery",
      robot_link: "Link to the base",
      robot_camera: "Camera",
      robot_stale: "no news from the robot for {s} s",
      link_up: "up",
      link_down: "down",
      camera_fps: "{fps} frames/s",
      camera_old: "{fps} frames/s, newest frame {s} s old",
      pose: "x {x} m, y {y} m, {yaw}°",
      resume: "Resume",
      homed: "The robot is at home",
      resumed: "The robot may move again.",
      homed_done: "Noted: the robot is at home.",
      action_failed: "Not done: {error}",
      map_alt: "Map of the corridor with the robot",
      map_caption: "Map",
      camera_alt: "The robot's camera",
      camera_caption: "Camera",
      log_title: "Latest events",
      transition_line: "{source} → {target}: {why}",
      read_line: "door {door} reads “{text}” ({person})",
      read_nobody: "door {door} reads “{text}” (nobody in the directory)",
      network: "the daemon did not answer",
      forbidden: "your role may not do that",
      http_error: "HTTP {status}",
      states: {
        queued: "waiting for a trip",
        running: "on the robot's tray",
        delivered: "handed over",
        failed: "not delivered (see the reason)",
        cancelled: "cancelled",
        interrupted: "interrupted; queued again once",
      },
      robot_states: {
        idle: "at home, waiting for mail",
        trip: "on a trip",
        waiting: "waiting (see the status)",
        estop: "emergency stop latched",
        needs_homing: "must be put at home by hand",
        stopped: "the daemon has stopped",
      },
    },
    es: {
      subtitle: "Robot del correo interno",
      estop: "STOP",
      estop_title: "Parada de emergencia: detener el robot ya",
      estop_banner: "Parada de emergencia activa",
      estop_banner_hint: "El robot no se mueve hasta que un operador lo reanude.",
      estop_sent: "STOP enviado: el robot se está deteniendo.",
      estop_failed: "El STOP no llegó al robot ({error}). Púlselo otra vez o use el botón del propio robot.",
      session_lost: "Su sesión no es válida (o ha caducado): abra de nuevo el enlace de acceso.",
      live: "en directo",
      offline: "reconectando…",
      me: "{name} ({role})",
      role_operator: "operador",
      role_staff: "personal",
      request_title: "Pedir un envío",
      recipient: "Destinatario",
      recipient_placeholder: "Escriba un nombre, p. ej. nunez",
      sender: "Remitente",
      note: "Nota",
      submit: "Pedir envío",
      sending: "Enviando…",
      need_recipient: "Indique el nombre del destinatario.",
      requested: "Envío n.º {id} para {name} en cola.",
      not_found: "«{name}» no está en el directorio.",
      did_you_mean: "¿Quería decir…?",
      request_failed: "No se pidió el envío: {error}",
      queue_title: "Cola",
      queue_empty: "Aún no hay envíos.",
      col_id: "n.º",
      col_recipient: "Destinatario",
      col_sender: "Remitente",
      col_note: "Nota",
      col_state: "Estado",
      col_attempts: "Viajes",
      col_reason: "Motivo",
      col_created: "Pedido",
      col_actions: "Acciones",
      door: "puerta {door}",
      cancel: "Cancelar",
      cancelled: "Envío n.º {id} cancelado.",
      cancel_failed: "No se canceló el envío n.º {id}: {error}",
      robot_title: "Robot",
      robot_state: "Estado",
      robot_status: "Situación",
      robot_mission: "Misión",
      robot_trip: "En la bandeja",
      robot_pose: "Posición",
      robot_battery: "Batería",
      robot_link: "Enlace con la base",
      robot_camera: "Cámara",
      robot_stale: "sin noticias del robot desde hace {s} s",
      link_up: "activo",
      link_down: "caído",
      camera_fps: "{fps} imágenes/s",
      camera_old: "{fps} imágenes/s, la última de hace {s} s",
      pose: "x {x} m, y {y} m, {yaw}°",
      resume: "Reanudar",
      homed: "El robot está en casa",
      resumed: "El robot puede volver a moverse.",
      homed_done: "Anotado: el robot está en casa.",
      action_failed: "No se hizo: {error}",
      map_alt: "Plano del pasillo con el robot",
      map_caption: "Plano",
      camera_alt: "La cámara del robot",
      camera_caption: "Cámara",
      log_title: "Últimos sucesos",
      transition_line: "{source} → {target}: {why}",
      read_line: "la puerta {door} dice «{text}» ({person})",
      read_nobody: "la puerta {door} dice «{text}» (nadie del directorio)",
      network: "el servicio no respondió",
      forbidden: "su papel no lo permite",
      http_error: "HTTP {status}",
      states: {
        queued: "esperando un viaje",
        running: "en la bandeja del robot",
        delivered: "entregado",
        failed: "no entregado (vea el motivo)",
        cancelled: "cancelado",
        interrupted: "interrumpido; vuelve a la cola una vez",
      },
      robot_states: {
        idle: "en casa, esperando correo",
        trip: "de viaje",
        waiting: "esperando (vea la situación)",
        estop: "parada de emergencia activa",
        needs_homing: "hay que llevarlo a casa a mano",
        stopped: "el servicio se ha detenido",
      },
    },
  };

  const LANG = document.documentElement.lang.toLowerCase().startsWith("es") ? "es" : "en";
  const MAP_PERIOD_MS = 1000;
  const CAMERA_PERIOD_MS = 500;
  const RECONNECT_MS = 3000;
  const ROBOT_STALE_S = 5;
  const MAX_ROWS = 200; // the queue shows the newest; ended ones beyond this are dropped
  const MAX_SUGGESTIONS = 8;
  const MAX_LOG = 12;
  const MAX_MESSAGES = 4;
  const MESSAGE_MS = 8000;
  const ENDED = ["delivered", "failed", "cancelled"];

  /** The string `key` in the page's language, `{name}` placeholders filled from `vars`. */
  function t(key, vars) {
    const table = STRINGS[LANG];
    let text = key in table ? table[key] : STRINGS.en[key];
    if (text === undefined) {
      return key;
    }
    if (vars) {
      text = text.replace(/\{(\w+)\}/g, (whole, name) => (name in vars ? String(vars[name]) : whole));
    }
    return text;
  }

  /** A state's words: `group` is "states" or "robot_states". */
  function describe(group, state) {
    const words = STRINGS[LANG][group][state] || STRINGS.en[group][state];
    return words || "";
  }

  /** Lower case without accents: what the suggestions compare ("Núñez" and "nunez" match). */
  function fold(text) {
    return String(text).normalize("NFD").replace(/[\u0300-\u036f]/g, "").toLowerCase();
  }

  const $ = (selector) => document.querySelector(selector);

  function element(tag, className, text) {
    const made = document.createElement(tag);
    if (className) {
      made.className = className;
    }
    if (text !== undefined && text !== null) {
      made.textContent = String(text);
    }
    return made;
  }

  function applyStrings() {
    for (const node of document.querySelectorAll("[data-i18n]")) {
      node.textContent = t(node.dataset.i18n);
    }
    for (const [attribute, data] of [
      ["placeholder", "i18nPlaceholder"],
      ["title", "i18nTitle"],
      ["alt", "i18nAlt"],
    ]) {
      for (const node of document.querySelectorAll(`[data-i18n-${attribute}]`)) {
        node.setAttribute(attribute, t(node.dataset[data]));
      }
    }
  }

  // --- requests -----------------------------------------------------------------------------

  class ApiError extends Error {
    /** An answer that was not 2xx (`status` 0: no answer at all). */
    constructor(status, message, detail) {
      super(message);
      this.status = status;
      this.detail = detail;
    }
  }

  /** JSON to and from the API with the session cookie; a non-2xx answer throws ApiError. */
  async function api(method, path, body) {
    const init = { method, credentials: "same-origin", headers: { Accept: "application/json" } };
    if (body !== undefined) {
      init.headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    let response;
    try {
      response = await fetch(path, init);
    } catch (err) {
      throw new ApiError(0, t("network"), null);
    }
    let data = null;
    if ((response.headers.get("Content-Type") || "").includes("json")) {
      try {
        data = await response.json();
      } catch (err) {
        data = null;
      }
    }
    if (!response.ok) {
      if (response.status === 401) {
        sessionLost();
      }
      throw new ApiError(response.status, errorText(response, data), data && data.detail);
    }
    return data;
  }

  function errorText(response, data) {
    if (data && typeof data.error === "string" && data.error) {
      return data.error;
    }
    if (data && typeof data.detail === "string" && data.detail) {
      return data.detail;
    }
    if (response.status === 403) {
      return t("forbidden");
    }
    return t("http_error", { status: response.status });
  }

  let sessionEnded = false;

  function sessionLost() {
    sessionEnded = true;
    $("#session-banner").hidden = false;
  }

  /** A short note under the header, gone after a while (errors stay longer). */
  function notify(text, kind) {
    const box = $("#messages");
    const note = element("p", `message message-${kind || "info"}`, text);
    box.prepend(note);
    while (box.children.length > MAX_MESSAGES) {
      box.lastElementChild.remove();
    }
    setTimeout(() => note.remove(), kind === "error" ? 2 * MESSAGE_MS : MESSAGE_MS);
  }

  function randomKey() {
    // crypto.randomUUID needs a secure context; the robot's page may be plain http on the LAN
    const bytes = crypto.getRandomValues(new Uint8Array(16));
    return "web-" + Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
  }

  // --- the recipient's suggestions ----------------------------------------------------------

  let people = []; // {name, title, room, door, folded: {name, full, words, room}}

  function setDirectory(list) {
    people = (Array.isArray(list) ? list : [])
      .filter((p) => p && typeof p.name === "string")
      .map((p) => ({
        name: p.name,
        title: p.title || "",
        room: p.room || "",
        door: p.door || "",
        folded: {
          name: fold(p.name),
          full: fold(`${p.title || ""} ${p.name}`),
          words: fold(p.name).split(/[\s.-]+/).filter(Boolean),
          room: fold(p.room || ""),
        },
      }));
    // a name typed before the directory came
    if (document.activeElement === recipientInput && recipientInput.value.trim()) {
      showSuggestions();
    }
  }

  /** The people `query` may mean, best first: the name starts with it, then every word of the
   * query starts a word of the name, then it appears anywhere in the title and name, then the
   * room starts with it. */
  function suggestionsFor(query) {
    const q = fold(query).trim().replace(/\s+/g, " ");
    if (!q) {
      return [];
    }
    const words = q.split(/[\s.]+/).filter(Boolean);
    const scored = [];
    for (const person of people) {
      const f = person.folded;
      let score = null;
      if (f.name.startsWith(q)) {
        score = 0;
      } else if (words.every((w) => f.words.some((nameWord) => nameWord.startsWith(w)))) {
        score = 1;
      } else if (f.full.includes(q)) {
        score = 2;
      } else if (f.room && f.room.startsWith(q)) {
        score = 3;
      }
      if (score !== null) {
        scored.push({ score, person });
      }
    }
    scored.sort((a, b) => a.score - b.score || a.person.name.localeCompare(b.person.name, LANG));
    return scored.slice(0, MAX_SUGGESTIONS).map((s) => s.person);
  }

  const recipientInput = $("#recipient");
  const suggestionList = $("#suggestions");
  let active = -1; // the suggestion the arrow keys are on

  function showSuggestions() {
    const found = suggestionsFor(recipientInput.value);
    suggestionList.replaceChildren();
    active = -1;
    // one exact match needs no list
    if (found.length === 1 && found[0].name === recipientInput.value.trim()) {
      found.length = 0;
    }
    found.forEach((person, index) => {
      const item = element("li", "suggestion");
      item.id = `suggestion-${index}`;
      item.setAttribute("role", "option");
      item.setAttribute("aria-selected", "false");
      item.dataset.name = person.name;
      item.append(element("span", "name", person.name));
      const where = [person.title, person.room].filter(Boolean).join(" · ");
      if (where) {
        item.append(element("span", "where", where));
      }
      suggestionList.append(item);
    });
    const open = found.length > 0;
    suggestionList.hidden = !open;
    recipientInput.setAttribute("aria-expanded", String(open));
    recipientInput.removeAttribute("aria-activedescendant");
  }

  function hideSuggestions() {
    suggestionList.hidden = true;
    active = -1;
    recipientInput.setAttribute("aria-expanded", "false");
    recipientInput.removeAttribute("aria-activedescendant");
  }

  function pick(name) {
    recipientInput.value = name;
    hideSuggestions();
    clearFormError();
    recipientInput.focus();
  }

  function moveActive(step) {
    const items = suggestionList.children;
    if (suggestionList.hidden || items.length === 0) {
      return;
    }
    if (active >= 0) {
      items[active].setAttribute("aria-selected", "false");
    }
    active = (active + step + items.length) % items.length;
    items[active].setAttribute("aria-selected", "true");
    recipientInput.setAttribute("aria-activedescendant", items[active].id);
  }

  recipientInput.addEventListener("input", showSuggestions);
  recipientInput.addEventListener("focus", () => {
    if (recipientInput.value.trim()) {
      showSuggestions();
    }
  });
  recipientInput.addEventListener("blur", hideSuggestions);
  recipientInput.addEventListener("keydown", (event) => {
    if (event.key === "ArrowDown" || event.key === "ArrowUp") {
      if (suggestionList.hidden) {
        showSuggestions();
      }
      moveActive(event.key === "ArrowDown" ? 1 : -1);
      event.preventDefault();
    } else if (event.key === "Enter" && !suggestionList.hidden && active >= 0) {
      pick(suggestionList.children[active].dataset.name);
      event.preventDefault(); // picking is not submitting
    } else if (event.key === "Escape" && !suggestionList.hidden) {
      hideSuggestions();
      event.preventDefault();
    }
  });
  // pressing on the list must not blur the input (which would close the list before the click)
  suggestionList.addEventListener("mousedown", (event) => event.preventDefault());
  suggestionList.addEventListener("click", (event) => {
    const item = event.target.closest(".suggestion");
    if (item) {
      pick(item.dataset.name);
    }
  });

  // --- the form -----------------------------------------------------------------------------

  const form = $("#deliver");
  const submitButton = form.querySelector("button[type=submit]");
  const formError = $("#deliver-error");
  let pendingKey = null; // one request's idempotency key, kept while no answer came
  let sending = false;

  function clearFormError() {
    formError.hidden = true;
    formError.querySelector(".error-text").textContent = "";
    formError.querySelector(".closest").replaceChildren();
    formError.querySelector(".closest-title").hidden = true;
  }

  function showFormError(text, closest) {
    formError.querySelector(".error-text").textContent = text;
    const list = formError.querySelector(".closest");
    list.replaceChildren();
    for (const name of closest || []) {
      const item = element("li");
      const button = element("button", "closest-name", name);
      button.type = "button";
      button.dataset.name = name;
      item.append(button);
      list.append(item);
    }
    formError.querySelector(".closest-title").hidden = !(closest && closest.length);
    formError.hidden = false;
  }

  formError.querySelector(".closest").addEventListener("click", (event) => {
    const button = event.target.closest(".closest-name");
    if (button) {
      pick(button.dataset.name);
      submitButton.focus();
    }
  });

  // a changed form is a new request: it must not reuse the key of one that got no answer
  form.addEventListener("input", () => {
    pendingKey = null;
  });

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    if (sending) {
      return;
    }
    hideSuggestions();
    const values = new FormData(form);
    const recipient = String(values.get("recipient") || "").trim();
    const sender = String(values.get("sender") || "").trim();
    const note = String(values.get("note") || "").trim();
    if (!recipient) {
      showFormError(t("need_recipient"));
      recipientInput.focus();
      return;
    }
    pendingKey = pendingKey || randomKey();
    const body = { recipient, key: pendingKey };
    if (sender) {
      body.sender = sender;
    }
    if (note) {
      body.note = note;
    }
    sending = true;
    submitButton.disabled = true;
    submitButton.textContent = t("sending");
    try {
      const job = await api("POST", "/api/deliveries", body);
      pendingKey = null;
      clearFormError();
      upsertJob(job, true);
      notify(t("requested", { id: job.id, name: job.recipient }));
      // the same person often sends several: the sender stays
      recipientInput.value = "";
      form.elements.note.value = "";
      recipientInput.focus();
    } catch (err) {
      if (!(err instanceof ApiError)) {
        throw err;
      }
      if (err.status !== 0) {
        pendingKey = null; // answered: the next press is a new request
      }
      const closest = err.detail && Array.isArray(err.detail.closest) ? err.detail.closest : null;
      if (err.status === 422 && closest) {
        showFormError(t("not_found", { name: recipient }), closest);
      } else {
        showFormError(t("request_failed", { error: err.message }));
      }
    } finally {
      sending = false;
      submitButton.disabled = false;
      submitButton.textContent = t("submit");
    }
  });

  // --- the queue ----------------------------------------------------------------------------

  const queueBody = $("#queue");
  const rows = new Map(); // job id -> {job, row}

  /** How far a job has come, to drop a snapshot older than what the page shows: a snapshot
   * (the answer to a POST or a GET) can be overtaken by the event stream. Ended is final;
   * otherwise each trip (`attempts` counts them) goes queued, running, interrupted. */
  function progress(job) {
    if (ENDED.includes(job.state)) {
      return Infinity;
    }
    const attempts = Number(job.attempts) || 0;
    if (job.state === "queued") {
      return 3 * (attempts + 1);
    }
    return 3 * attempts + (job.state === "running" ? 1 : 2);
  }

  function formatTime(value) {
    if (value === null || value === undefined || value === "") {
      return "";
    }
    const date = typeof value === "number" ? new Date(value * 1000) : new Date(value);
    if (Number.isNaN(date.getTime())) {
      return "";
    }
    const today = date.toDateString() === new Date().toDateString();
    const options = today
      ? { hour: "2-digit", minute: "2-digit" }
      : { day: "numeric", month: "short", hour: "2-digit", minute: "2-digit" };
    return date.toLocaleString(LANG, options);
  }

  function makeRow(id) {
    const row = element("tr", "job");
    row.dataset.id = String(id);
    const cells = [
      ["id", "col_id"],
      ["who", "col_recipient"],
      ["sender", "col_sender"],
      ["note", "col_note"],
      ["state-cell", "col_state"],
      ["attempts", "col_attempts"],
      ["reason", "col_reason"],
      ["created", "col_created"],
      ["actions", "col_actions"],
    ];
    for (const [name, label] of cells) {
      const cell = element("td", name);
      cell.dataset.label = t(label); // narrow screens show it before the value
      row.append(cell);
    }
    const who = row.querySelector(".who");
    who.append(element("span", "recipient"), element("span", "door"));
    row.querySelector(".state-cell").append(element("span", "state"), element("span", "state-words"));
    const cancel = element("button", "cancel", t("cancel"));
    cancel.type = "button";
    row.querySelector(".actions").append(cancel);
    return row;
  }

  function fillRow(row, job) {
    row.dataset.state = job.state;
    row.querySelector(".id").textContent = `#${job.id}`;
    row.querySelector(".recipient").textContent = job.recipient || "";
    row.querySelector(".door").textContent = job.door ? t("door", { door: job.door }) : "";
    row.querySelector(".sender").textContent = job.sender || "";
    row.querySelector(".note").textContent = job.note || "";
    const state = row.querySelector(".state");
    state.textContent = job.state; // the API's word; the page's language below it
    row.querySelector(".state-words").textContent = describe("states", job.state);
    row.querySelector(".attempts").textContent = String(job.attempts ?? "");
    row.querySelector(".reason").textContent = job.reason || "";
    const created = row.querySelector(".created");
    created.textContent = formatTime(job.created_at);
    created.title = job.finished_at ? formatTime(job.finished_at) : "";
    row.querySelector(".cancel").hidden = job.state !== "queued";
  }

  /** Insert or replace a job's row; `snapshot`: from a request's answer, which may be older
   * than the event stream's news (kept only if it is not behind the row). */
  function upsertJob(job, snapshot) {
    if (!job || job.id === undefined || job.id === null) {
      return;
    }
    const id = Number(job.id);
    const known = rows.get(id);
    if (known && snapshot && progress(job) < progress(known.job)) {
      return;
    }
    if (known) {
      fillRow(known.row, job);
      known.job = job;
      return;
    }
    const row = makeRow(id);
    fillRow(row, job);
    // newest first
    const after = [...rows.keys()].filter((other) => other < id).sort((a, b) => b - a)[0];
    queueBody.insertBefore(row, after === undefined ? null : rows.get(after).row);
    rows.set(id, { job, row });
    trimRows();
    $("#queue-empty").hidden = rows.size > 0;
  }

  function trimRows() {
    if (rows.size <= MAX_ROWS) {
      return;
    }
    const ended = [...rows.entries()]
      .filter(([, entry]) => ENDED.includes(entry.job.state))
      .map(([id]) => id)
      .sort((a, b) => a - b);
    for (const id of ended.slice(0, rows.size - MAX_ROWS)) {
      rows.get(id).row.remove();
      rows.delete(id);
    }
  }

  queueBody.addEventListener("click", async (event) => {
    const button = event.target.closest(".cancel");
    if (!button) {
      return;
    }
    const id = Number(button.closest("tr").dataset.id);
    button.disabled = true;
    try {
      upsertJob(await api("POST", `/api/deliveries/${id}/cancel`), true);
      notify(t("cancelled", { id }));
    } catch (err) {
      notify(t("cancel_failed", { id, error: err.message }), "error");
    } finally {
      button.disabled = false;
    }
  });

  async function loadQueue() {
    const jobs = await api("GET", "/api/deliveries");
    for (const job of Array.isArray(jobs) ? jobs : []) {
      upsertJob(job, true);
    }
    $("#queue-empty").hidden = rows.size > 0;
  }

  // --- the robot ----------------------------------------------------------------------------

  const robotPanel = $("#robot");
  let robotSeenAt = 0; // performance.now() of the last robot object

  function fixed(value, digits) {
    return typeof value === "number" && Number.isFinite(value) ? value.toFixed(digits) : null;
  }

  function showEstop(latched) {
    $("#estop-banner").hidden = !latched;
    document.body.classList.toggle("estopped", latched);
  }

  function showRobot(robot) {
    if (!robot || typeof robot !== "object") {
      return;
    }
    robotSeenAt = performance.now();
    robotPanel.classList.remove("stale");
    robotPanel.dataset.state = robot.state || "";
    const state = $("#robot-state");
    state.textContent = robot.state || "—"; // the API's word; the page's language beside it
    $("#robot-state-words").textContent = describe("robot_states", robot.state);
    $("#robot-status").textContent = robot.status || "—";
    $("#robot-mission").textContent = robot.mission_state || "—";
    const recipients = robot.trip && Array.isArray(robot.trip.recipients) ? robot.trip.recipients : [];
    $("#robot-trip").textContent = recipients.length ? recipients.join(", ") : "—";
    const e = robot.estimate;
    $("#robot-pose").textContent =
      e && fixed(e.x_m, 2) !== null
        ? t("pose", { x: fixed(e.x_m, 2), y: fixed(e.y_m, 2), yaw: fixed(e.yaw_deg, 0) })
        : "—";
    const volts = fixed(robot.battery_v, 1);
    $("#robot-battery").textContent = volts === null ? "—" : `${volts} V`;
    const up = Boolean(robot.link && robot.link.up);
    const link = $("#robot-link");
    link.textContent = robot.link ? t(up ? "link_up" : "link_down") : "—";
    link.dataset.up = up ? "yes" : "no";
    const camera = robot.camera || {};
    const fps = fixed(camera.fps, 1);
    const age = fixed(camera.age_s, 1);
    $("#robot-camera").textContent =
      fps === null ? "—" : camera.age_s > 2 ? t("camera_old", { fps, s: age }) : t("camera_fps", { fps });
    showEstop(Boolean(robot.estop));
  }

  async function loadRobot() {
    showRobot(await api("GET", "/api/robot"));
  }

  setInterval(() => {
    if (robotSeenAt && (performance.now() - robotSeenAt) / 1000 > ROBOT_STALE_S) {
      robotPanel.classList.add("stale");
      robotPanel.title = t("robot_stale", {
        s: Math.round((performance.now() - robotSeenAt) / 1000),
      });
    } else {
      robotPanel.removeAttribute("title");
    }
  }, 1000);

  function logLine(text, kind) {
    const log = $("#robot-log");
    const item = element("li", `log-${kind}`);
    item.append(element("time", "at", new Date().toLocaleTimeString(LANG)), element("span", "what", text));
    log.prepend(item);
    while (log.children.length > MAX_LOG) {
      log.lastElementChild.remove();
    }
  }

  function showTransition(change) {
    if (change && change.source && change.target) {
      const why = change.why || change.event || "";
      logLine(t("transition_line", { source: change.source, target: change.target, why }), "transition");
    }
  }

  function showRead(read) {
    if (read && read.door) {
      const vars = { door: read.door, text: read.text || "", person: read.person || "" };
      logLine(t(read.person ? "read_line" : "read_nobody", vars), "read");
    }
  }

  /** Press and report a robot button; the API answers `{"estop": ...}` to stop and resume. */
  async function robotAction(path, done, attempts) {
    let lastError = null;
    for (let i = 0; i < attempts; i++) {
      try {
        const answer = await api("POST", path);
        if (answer && typeof answer.estop === "boolean") {
          showEstop(answer.estop);
        }
        notify(t(done));
        loadRobot().catch(() => {}); // the stream brings it too, within half a second
        return;
      } catch (err) {
        lastError = err;
        if (err.status !== 0) {
          break; // the daemon answered: trying again would get the same answer
        }
      }
    }
    throw lastError;
  }

  $("#estop").addEventListener("click", () => {
    // STOP is latched and idempotent: a lost request is sent again
    robotAction("/api/robot/stop", "estop_sent", 3).catch((err) =>
      notify(t("estop_failed", { error: err.message }), "error"),
    );
  });
  $("#resume").addEventListener("click", () => {
    robotAction("/api/robot/resume", "resumed", 1).catch((err) =>
      notify(t("action_failed", { error: err.message }), "error"),
    );
  });
  $("#homed").addEventListener("click", () => {
    robotAction("/api/robot/homed", "homed_done", 1).catch((err) =>
      notify(t("action_failed", { error: err.message }), "error"),
    );
  });

  async function loadMe() {
    const me = await api("GET", "/api/me");
    const role = me && me.role;
    const roleWords = role === "operator" || role === "staff" ? t(`role_${role}`) : String(role || "");
    $("#me").textContent = t("me", { name: (me && me.name) || "", role: roleWords });
    for (const id of ["#resume", "#homed"]) {
      $(id).hidden = role !== "operator";
    }
  }

  // --- the pictures -------------------------------------------------------------------------

  /** Show `path` in `img`, fetched again `period_ms` after the last request began (one request
   * at a time; none while the page is hidden). */
  function refreshImage(img, path, periodMs) {
    let startedAt = 0;
    let timer = null;
    let loading = false;
    let count = 0;
    function next() {
      timer = null;
      if (document.hidden || sessionEnded) {
        return;
      }
      loading = true;
      startedAt = performance.now();
      count += 1;
      img.src = `${path}?t=${Date.now()}-${count}`;
    }
    function settle(ok) {
      loading = false;
      img.classList.toggle("stale", !ok);
      timer = setTimeout(next, Math.max(0, periodMs - (performance.now() - startedAt)));
    }
    img.addEventListener("load", () => settle(true));
    img.addEventListener("error", () => settle(false));
    document.addEventListener("visibilitychange", () => {
      if (!document.hidden && !loading && timer === null) {
        next();
      }
    });
    next();
  }

  // --- the event stream ---------------------------------------------------------------------

  function setLive(live) {
    const mark = $("#live");
    mark.dataset.live = live ? "yes" : "no";
    mark.textContent = t(live ? "live" : "offline");
  }

  function parse(data) {
    try {
      return JSON.parse(data);
    } catch (err) {
      return null;
    }
  }

  function connect() {
    const source = new EventSource("/api/events");
    source.addEventListener("open", () => {
      setLive(true);
      // what changed while the stream was down (or before it opened)
      loadQueue().catch(() => {});
      loadRobot().catch(() => {});
    });
    source.addEventListener("job", (event) => upsertJob(parse(event.data), false));
    source.addEventListener("robot", (event) => showRobot(parse(event.data)));
    source.addEventListener("transition", (event) => showTransition(parse(event.data)));
    source.addEventListener("read", (event) => showRead(parse(event.data)));
    source.addEventListener("error", () => {
      setLive(false);
      // EventSource retries by itself unless the answer was not a stream (a 401, say)
      if (source.readyState === EventSource.CLOSED) {
        source.close();
        setTimeout(reconnect, RECONNECT_MS);
      }
    });
  }

  async function reconnect() {
    try {
      await api("GET", "/api/me"); // a 401 here ends the session: no more tries
    } catch (err) {
      if (err.status === 401) {
        return;
      }
    }
    connect();
  }

  // --- start --------------------------------------------------------------------------------

  // the login link's token must not stay in the address bar (the server redirects; this is
  // for a page reached some other way)
  if (/[?&]token=/.test(window.location.search)) {
    window.history.replaceState(null, "", window.location.pathname);
  }
  applyStrings();
  // a 401 shows the session's banner instead
  const failed = (err) => err.status !== 401 && notify(err.message, "error");
  loadMe().catch(failed);
  api("GET", "/api/directory").then(setDirectory, failed);
  loadQueue().catch(failed);
  loadRobot().catch(failed);
  connect();
  refreshImage($("#map"), "/api/map.svg", MAP_PERIOD_MS);
  refreshImage($("#camera"), "/api/camera.jpg", CAMERA_PERIOD_MS);
})();
