// Run the Khronos glTF validator (npm gltf-validator) on each file named on the
// command line; print one JSON array of {file, numErrors, numWarnings, numInfos,
// numHints, messages} to stdout.  External buffers are read relative to the file.
import fs from "node:fs";
import path from "node:path";
import validator from "gltf-validator";

const reports = [];
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      fs.promises.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  reports.push({ file, numErrors, numWarnings, numInfos, numHints, messages });
}
process.stdout.write(JSON.stringify(reports));
