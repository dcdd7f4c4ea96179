import { render } from "preact";
import { createConsoleApi } from "./console/httpApi";
import { App } from "./app/App";
import { createApiClient } from "./shared/api/client";
import { createReviewApi } from "./workbench/reviewApi";
import "./styles.css";

// One HTTP client for the whole app; the console and the workbench call through it.
const client = createApiClient();
const root = document.getElementById("app");
if (root) render(<App api={createConsoleApi(client)} review={createReviewApi(client)} />, root);
