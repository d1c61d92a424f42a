// Following a job live: server-sent events, with polling as the fallback when the stream
// cannot be opened or drops (EventSource gives no status code, so GET /api/jobs/{id} tells).

import { api, errorMessage } from "../api/client";
import { TERMINAL_JOB_STATES, type Job } from "../api/types";

export const POLL_INTERVAL_MS = 1000;

export function isTerminal(job: Pick<Job, "state">): boolean {
  return TERMINAL_JOB_STATES.includes(job.state);
}

/** Progress clamped to 0..100 [%]; a finished job is 100 %. */
export function progressPercent(job: Pick<Job, "state" | "progress">): number {
  if (job.state === "succeeded") return 100;
  const value = Number.isFinite(job.progress) ? job.progress : 0;
  return Math.min(100, Math.max(0, value));
}

export interface JobFollower {
  stop(): void;
}

export interface JobCallbacks {
  onUpdate(job: Job): void;
  onError(message: string): void;
}

export function followJob(jobId: string, callbacks: JobCallbacks): JobFollower {
  let stopped = false;
  let source: EventSource | null = null;
  let timer: number | undefined;

  const deliver = (job: Job): void => {
    if (stopped) return;
    callbacks.onUpdate(job);
    if (isTerminal(job)) stop();
  };
  const poll = async (): Promise<void> => {
    if (stopped) return;
    try {
      deliver(await api.get("/api/jobs/{job_id}", { path: { job_id: jobId } }));
    } catch (error) {
      callbacks.onError(errorMessage(error));
      stop();
      return;
    }
    if (!stopped) timer = window.setTimeout(() => void poll(), POLL_INTERVAL_MS);
  };
  const stop = (): void => {
    stopped = true;
    source?.close();
    window.clearTimeout(timer);
  };

  source = new EventSource(api.url("/api/jobs/{job_id}/events", { path: { job_id: jobId } }), { withCredentials: true });
  source.addEventListener("job", (event) => deliver(JSON.parse((event as MessageEvent<string>).data) as Job));
  source.onerror = () => {
    source?.close();
    source = null;
    void poll();
  };
  return { stop };
}
