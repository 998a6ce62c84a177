// MathJax 3 settings for pymdownx.arithmatex (generic mode): typeset the math it marks, and the
// math of headings in the navigation and table of contents (their text is plain \( ... \)).
// MathJax itself is served with the site (javascripts/mathjax/, copied by docs/_hooks/site.py).
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex|md-ellipsis",
  },
};
