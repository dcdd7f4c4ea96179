import { render } from "preact";
import { createHttpApi } from "./api/http";
import { App } from "./components/App";
import "./styles.css";

const root = document.getElementById("app");
if (root) render(<App api={createHttpApi()} />, root);
