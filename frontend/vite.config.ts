import { defineConfig } from "vitest/config";

// The backend serves dist/ and answers /api; during `vite dev` the API is proxied to it.
export default defineConfig({
  build: {
    outDir: "dist",
    emptyOutDir: true,
    sourcemap: false,
    chunkSizeWarningLimit: 400,
  },
  server: {
    proxy: { "/api": process.env.REGENLAB_API_URL ?? "http://127.0.0.1:8000" },
  },
  test: {
    include: ["src/**/*.test.ts"],
    environment: "node",
  },
});
