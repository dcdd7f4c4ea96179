import { render } from "preact";
import { createHttpApi } from "./console/httpApi";
import { App } from "./console/Console";
import "./styles.css";

const root = document.getElementById("app");
if (root) render(<App api={createHttpApi()} />, root);
