// A tiny element builder: text is always set as text, never parsed as HTML.

type Child = Node | string | number | null | undefined | false;
type Attrs = Record<string, string | number | boolean | null | undefined>;

export function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Attrs = {},
  ...children: Child[]
): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs)) {
    if (value === null || value === undefined || value === false) continue;
    node.setAttribute(name, value === true ? "" : String(value));
  }
  append(node, ...children);
  return node;
}

export function append(parent: Node, ...children: Child[]): void {
  for (const child of children) {
    if (child === null || child === undefined || child === false) continue;
    parent.appendChild(typeof child === "object" ? child : document.createTextNode(String(child)));
  }
}

export function clear(node: Node): void {
  while (node.firstChild) node.removeChild(node.firstChild);
}

export function errorBox(message: string, testid = "error"): HTMLElement {
  return el("p", { class: "error", role: "alert", "data-testid": testid }, message);
}

export function progressBar(testid: string, label: string): { root: HTMLElement; set(percent: number | null, text?: string): void } {
  const bar = el("progress", { max: 100, "data-testid": `${testid}-bar`, "aria-label": label });
  const text = el("span", { class: "progress-text", "data-testid": `${testid}-text` });
  const root = el("div", { class: "progress", "data-testid": testid }, el("span", { class: "progress-label" }, label), bar, text);
  return {
    root,
    set(percent, message) {
      if (percent === null) bar.removeAttribute("value");
      else bar.value = percent;
      text.textContent = message ?? (percent === null ? "" : `${percent.toFixed(0)} %`);
    },
  };
}
