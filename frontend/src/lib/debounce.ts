// Re-query helpers: a debounced call (typing settles before a request goes out) and a
// generation counter so that only the latest request's answer is shown.

export interface Debounced {
  (): void;
  cancel(): void;
}

/** `fn` once, `wait_ms` after the last call. */
export function debounce(fn: () => void, wait_ms: number): Debounced {
  let timer: ReturnType<typeof setTimeout> | undefined;
  const call = (() => {
    if (timer !== undefined) clearTimeout(timer);
    timer = setTimeout(() => {
      timer = undefined;
      fn();
    }, wait_ms);
  }) as Debounced;
  call.cancel = () => {
    if (timer !== undefined) clearTimeout(timer);
    timer = undefined;
  };
  return call;
}

/** Hands out tickets; only the newest ticket is current (older answers are dropped). */
export class Latest {
  private generation = 0;

  next(): number {
    this.generation += 1;
    return this.generation;
  }

  isCurrent(ticket: number): boolean {
    return ticket === this.generation;
  }

  /** Makes every outstanding ticket stale (the page is going away). */
  invalidate(): void {
    this.generation += 1;
  }
}
