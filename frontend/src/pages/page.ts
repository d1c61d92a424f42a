// What a page is to the router: it renders into a root and returns how to stop it.

export type Cleanup = () => void;

export interface PageContext {
  navigate(path: string): void;
  /** Called when a page learns who is logged in (after login). */
  setUser(email: string | null): void;
}
