// Validates one glTF or GLB file with the Khronos glTF validator (npm gltf-validator) and
// prints the report's counts as one JSON line, {"errors": N, "warnings": N, "infos": N,
// "messages": [...]}, the messages being every error and warning (code, pointer, text).
// Used by tests/it/unwrap_file.rs on the files `relight unwrap` writes:
//   node tests/browser/validate-gltf.mjs FILE
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const file = process.argv[2];
if (!file) {
  console.error("usage: node validate-gltf.mjs FILE.gltf|FILE.glb");
  process.exit(2);
}
const bytes = new Uint8Array(await readFile(file));
const report = await validator.validateBytes(bytes, {
  uri: path.basename(file),
  maxIssues: 0,
  // Buffers and images referenced by relative URI, read beside the file.
  externalResourceFunction: async (uri) =>
    new Uint8Array(await readFile(path.join(path.dirname(file), decodeURIComponent(uri)))),
});
const issues = report.issues;
const messages = issues.messages
  .filter((m) => m.severity <= 1)
  .map((m) => ({ code: m.code, severity: m.severity === 0 ? "error" : "warning", pointer: m.pointer, message: m.message }));
console.log(
  JSON.stringify({
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    messages,
  }),
);
