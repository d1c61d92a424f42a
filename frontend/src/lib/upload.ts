// Multipart upload through XMLHttpRequest: fetch() cannot report upload progress.

import {
  ApiError, CSRF_HEADER, CSRF_VALUE, handleUnauthorized, toProblem, type Operation, type PathOf, type ResponseOf,
} from "../api/client";

const UPLOAD_PATH = "/api/trials" satisfies PathOf<"post">;
type UploadAccepted = ResponseOf<typeof UPLOAD_PATH, "post">;
type UploadForm = Operation<typeof UPLOAD_PATH, "post">["requestBody"]["content"]["multipart/form-data"];

/** The upload form's fields as the API declares them, the file a browser File. */
export type UploadFields = { [K in keyof UploadForm]: K extends "file" ? File : UploadForm[K] };

/** Fraction 0..1 of the request body sent; null while the size is unknown. */
export type ProgressListener = (fraction: number | null, sent_bytes: number) => void;

export function uploadFraction(loaded: number, total: number, lengthComputable: boolean): number | null {
  if (!lengthComputable || total <= 0) return null;
  return Math.min(1, Math.max(0, loaded / total));
}

export function uploadTrial(fields: UploadFields, onProgress: ProgressListener): Promise<UploadAccepted> {
  const form = new FormData();
  form.append("file", fields.file, fields.file.name);
  if (fields.patient_id) form.append("patient_id", fields.patient_id);
  if (fields.device_id) form.append("device_id", fields.device_id);
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", UPLOAD_PATH);
    xhr.setRequestHeader(CSRF_HEADER, CSRF_VALUE);
    xhr.setRequestHeader("Accept", "application/json");
    xhr.upload.onprogress = (event) => onProgress(uploadFraction(event.loaded, event.total, event.lengthComputable), event.loaded);
    xhr.onerror = () => reject(new Error("the upload failed: the server could not be reached"));
    xhr.onabort = () => reject(new Error("the upload was aborted"));
    xhr.onload = () => {
      if (xhr.status >= 200 && xhr.status < 300) {
        resolve(JSON.parse(xhr.responseText) as UploadAccepted);
        return;
      }
      if (xhr.status === 401) handleUnauthorized();
      reject(new ApiError(toProblem(xhr.status, xhr.statusText, xhr.responseText)));
    };
    xhr.send(form);
  });
}
