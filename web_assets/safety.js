// Page-wide safety shortcuts, run once per page by the station (viser RunJavascriptMessage).
//  - Esc latches the E-stop from anywhere on the page (one action, like the button).
//  - A hidden tab (switched away, minimised) releases the on-screen Drive deadman, because
//    browsers throttle background tabs and the operator is no longer watching.
if (!window.__hopperSafety) {
  window.__hopperSafety = true;
  const buttonLabelled = (...texts) =>
    [...document.querySelectorAll("button")].find((b) => texts.includes(b.textContent.trim()));
  const driveCheckbox = () => {
    const label = [...document.querySelectorAll("label")].find(
      (l) => l.textContent.trim() === "Drive",
    );
    return label ? document.getElementById(label.htmlFor) : null;
  };
  window.addEventListener(
    "keydown",
    (event) => {
      if (event.key !== "Escape") return;
      const estop = buttonLabelled("E-STOP", "E-STOP LATCHED"); // labelled by its state
      if (estop) estop.click();
    },
    true,
  );
  document.addEventListener("visibilitychange", () => {
    if (document.visibilityState !== "hidden") return;
    const drive = driveCheckbox();
    if (drive && drive.checked) drive.click();
  });
}
