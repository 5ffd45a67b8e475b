/* lightlab report: swap lightlab and Mitsuba in place, and the pixelated zoom. No network. */
(function () {
  "use strict";
  document.querySelectorAll("input.swipe-slider").forEach(function (slider) {
    var panel = slider.closest(".panel");
    var over = panel.querySelector("img.over");
    var update = function () {
      /* Mitsuba (on top) shows right of the handle, lightlab left of it */
      over.style.clipPath = "inset(0 0 0 " + slider.value + "%)";
    };
    slider.addEventListener("input", update);
    var swap = panel.querySelector("button.swap");
    if (swap) {
      swap.addEventListener("click", function () {
        slider.value = Number(slider.value) > 50 ? 0 : 100;
        update();
      });
    }
    update();
  });
  var section = document.getElementById("images");
  if (section) {
    var buttons = section.querySelectorAll(".zoom button[data-zoom]");
    var figures = section.querySelectorAll("figure[data-zoom]");
    buttons.forEach(function (button) {
      button.addEventListener("click", function () {
        var zoom = button.getAttribute("data-zoom");
        figures.forEach(function (f) {
          /* "auto": each image's own default, else the same integer zoom for all */
          f.style.setProperty("--zoom", zoom === "auto" ? f.getAttribute("data-zoom") : zoom);
        });
        buttons.forEach(function (b) { b.classList.toggle("on", b === button); });
      });
    });
  }
})();
/* anchors land below the sticky header, whatever its height (the navigation may wrap) */
(function () {
  "use strict";
  var header = document.querySelector("header.top");
  if (!header) { return; }
  var set = function () {
    document.documentElement.style.setProperty("--header-h", (header.getBoundingClientRect().height + 8) + "px");
  };
  set();
  window.addEventListener("resize", set);
  /* a link to something inside a folded table opens the fold */
  window.addEventListener("hashchange", function () {
    var target = document.getElementById(location.hash.slice(1));
    var fold = target && target.closest("details");
    if (fold && !fold.open) { fold.open = true; target.scrollIntoView(); }
  });
})();
